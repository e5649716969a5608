//! Road rules: speed-limit zones, stop lines (traffic lights and stop signs) and
//! pedestrians on zebra crossings, with what a car senses of them and the infractions it
//! commits.
//!
//! Everything here is a closed form of the car's own clock (its steps since it was
//! placed, [`crate::shard::DT`] each): a light's colour and a pedestrian's position at a
//! time depend on nothing else, so a car's world is the same alone or among thousands,
//! whatever the sharding, and after a snapshot is restored.
//!
//! Lines are crossed in driving order, like checkpoints: each car keeps the index of the
//! next speed-limit sign and of the next stop line, and tests only the segment its front
//! (the middle of its front edge) swept during the step against that line.
//!
//! The rules, as measured:
//! - **Speeding**: after a step, a speed above the zone's limit plus the rules'
//!   `tolerance`; the step's time and distance count, and the largest excess over the
//!   limit is kept. A zone starts when the front crosses its sign and holds until the
//!   next sign; before the first sign there is no limit.
//! - **Red light**: the front crosses a light's stop line while the light is red (at the
//!   time after the step); yellow is legal, as in CARLA's `RunningRedLightTest`.
//! - **Stop sign**: the front crosses a stop sign's line without the car having stood
//!   still (speed below [`STOPPED_SPEED`]) at some step while its front was within
//!   [`STOP_REACH`] of the line, CARLA's `RunningStopTest` rule.
//! - **Pedestrian hit**: the car's box touches a pedestrian's disc; the car's run ends
//!   as a crash.

use crate::error::{InputError, Result};
use crate::geometry::{segments_cross, Vec2};

/// Below this speed (m/s) a car stands still, for a stop sign.
pub const STOPPED_SPEED: f32 = 0.1;
/// How far before a stop sign's line (m) a car must have stood still.
pub const STOP_REACH: f32 = 4.0;
/// Network inputs of the speed-limit channel: the zone's limit over the top speed.
pub const SPEED_LIMIT_INPUTS: usize = 1;
/// Network inputs of the stop-line channel: the distance to the next stop line over the
/// sensor range, then one of red, yellow, green, stop sign, occupied crossing (all zero:
/// none within range, a stop sign already stood still at, a crossing nobody walks on).
pub const STOP_LINE_INPUTS: usize = 6;

/// A light's cycle: green, then yellow, then red (seconds each), shifted by `offset`
/// seconds: at a car's time `t` the light is where its cycle is at `t + offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightTiming {
    /// Seconds of green.
    pub green: f64,
    /// Seconds of yellow.
    pub yellow: f64,
    /// Seconds of red.
    pub red: f64,
    /// Where in its cycle the light is at time 0 (s).
    pub offset: f64,
}

/// What stands at a stop line now, as a car senses it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    /// A light showing red.
    Red,
    /// A light showing yellow.
    Yellow,
    /// A light showing green.
    Green,
    /// A stop sign.
    Stop,
    /// A stop sign at which the car has stood still: it may go.
    Cleared,
    /// A zebra crossing with a pedestrian walking across.
    Occupied,
    /// A zebra crossing nobody is walking across.
    Clear,
}

/// What controls a stop line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Control {
    /// A traffic light with its cycle.
    Light(LightTiming),
    /// A stop sign.
    StopSign,
    /// A zebra crossing: pedestrians `first .. first + count` of the road's walk along
    /// it. Yielding is the car's own interest: only hitting one is an infraction.
    Crossing {
        /// The first of its pedestrians.
        first: u32,
        /// How many walk on it.
        count: u32,
    },
}

/// A line across the road where a car may have to stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopLine {
    /// One end of the line.
    pub a: Vec2,
    /// The other end.
    pub b: Vec2,
    /// What stands there.
    pub control: Control,
}

/// A sign that starts a speed-limit zone where its line crosses the road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitSign {
    /// One end of the line.
    pub a: Vec2,
    /// The other end.
    pub b: Vec2,
    /// The zone's limit (m/s); infinite: no limit.
    pub limit: f32,
}

/// A pedestrian walking to and fro across the road: waits `wait` seconds at `from`, walks
/// to `to` at `speed`, waits there, walks back, and again, shifted by `offset` seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walker {
    /// Where the walk starts (m).
    pub from: Vec2,
    /// The far side (m).
    pub to: Vec2,
    /// Walking speed (m/s).
    pub speed: f64,
    /// Seconds waited at each side.
    pub wait: f64,
    /// Where in the walk the pedestrian is at time 0 (s).
    pub offset: f64,
    /// The pedestrian's disc radius (m).
    pub radius: f32,
}

/// The rules of one track.
#[derive(Clone, Debug, PartialEq)]
pub struct Rules {
    limits: Vec<LimitSign>,
    stop_lines: Vec<StopLine>,
    walkers: Vec<Walker>,
    /// Per walker, the middle of its path and how far from it the walker's disc can
    /// reach (half the path plus the radius): a car farther away cannot see or touch it.
    reaches: Vec<(Vec2, f32)>,
    tolerance: f32,
}

/// A car's progress through the rules and the infractions it committed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuleState {
    /// Index of the next speed-limit sign.
    pub next_limit: u32,
    /// The zone's limit (m/s), infinite before the first sign.
    pub limit: f32,
    /// Index of the next stop line.
    pub next_stop: u32,
    /// Whether the car has stood still within reach of the next stop line.
    pub stopped: bool,
    /// Infractions so far.
    pub infractions: Infractions,
}

/// The infractions of one car.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Infractions {
    /// Red lights run.
    pub red_lights: u32,
    /// Stop signs run.
    pub stop_signs: u32,
    /// Pedestrians hit (0 or 1: a hit ends the run).
    pub pedestrians_hit: u32,
    /// Steps driven over the limit plus the tolerance.
    pub speeding_steps: u32,
    /// Metres driven over the limit plus the tolerance.
    pub speeding_distance: f64,
    /// The largest excess over the limit (m/s) in those steps; 0 if none.
    pub speeding_excess: f64,
}

impl Default for RuleState {
    fn default() -> Self {
        Self {
            next_limit: 0,
            limit: f32::INFINITY,
            next_stop: 0,
            stopped: false,
            infractions: Infractions::default(),
        }
    }
}

impl LightTiming {
    /// The light's colour at time `t` (s).
    pub fn signal(&self, t: f64) -> Signal {
        let cycle = self.green + self.yellow + self.red;
        let u = (t + self.offset).rem_euclid(cycle);
        if u < self.green {
            Signal::Green
        } else if u < self.green + self.yellow {
            Signal::Yellow
        } else {
            Signal::Red
        }
    }
}

impl Rules {
    /// What stands at `line` at time `t`: a light's colour, a stop sign, a crossing
    /// occupied while one of its pedestrians is walking (not waiting at a side).
    pub fn signal(&self, line: &StopLine, t: f64) -> Signal {
        match line.control {
            Control::Light(timing) => timing.signal(t),
            Control::StopSign => Signal::Stop,
            Control::Crossing { first, count } => {
                let walkers = &self.walkers[first as usize..(first + count) as usize];
                if walkers.iter().any(|w| w.walking(t)) {
                    Signal::Occupied
                } else {
                    Signal::Clear
                }
            }
        }
    }
}

impl Walker {
    /// Seconds of one walk across.
    fn crossing(&self) -> f64 {
        (self.to - self.from).length() as f64 / self.speed
    }

    /// Where in its walk the pedestrian is at time `t`: the side it walks from, the side
    /// it walks to, and the seconds it has walked (<= 0 while it waits at the start,
    /// >= the crossing's time once it has arrived).
    fn phase(&self, t: f64) -> (Vec2, Vec2, f64, f64) {
        let crossing = self.crossing();
        let half = self.wait + crossing;
        let u = (t + self.offset).rem_euclid(2.0 * half);
        if u < half {
            (self.from, self.to, u - self.wait, crossing)
        } else {
            (self.to, self.from, u - half - self.wait, crossing)
        }
    }

    /// Where the pedestrian is at time `t` (s).
    pub fn position(&self, t: f64) -> Vec2 {
        let (start, end, along, crossing) = self.phase(t);
        if along <= 0.0 {
            return start;
        }
        let share = (along / crossing).min(1.0) as f32;
        start + (end - start) * share
    }

    /// Whether the pedestrian is walking across at time `t` (not waiting at a side).
    pub fn walking(&self, t: f64) -> bool {
        let (_, _, along, crossing) = self.phase(t);
        along > 0.0 && along < crossing
    }
}

impl Rules {
    /// Rules from their parts: signs and stop lines in driving order, `tolerance` the
    /// speed (m/s) above a limit that is not yet speeding. Every value must be finite
    /// (a limit may be infinite: no limit), limits and walking speeds > 0, waits,
    /// radii and tolerance >= 0, light phases >= 0 with a cycle > 0.
    pub fn new(
        limits: Vec<LimitSign>,
        stop_lines: Vec<StopLine>,
        walkers: Vec<Walker>,
        tolerance: f32,
    ) -> Result<Self> {
        let finite = |name: &str, values: &[f32]| -> Result<()> {
            match values.iter().find(|v| !v.is_finite()) {
                Some(v) => Err(InputError::new(format!("{name} must be finite, got {v}"))),
                None => Ok(()),
            }
        };
        for sign in &limits {
            finite(
                "speed-limit sign lines",
                &[sign.a.x, sign.a.y, sign.b.x, sign.b.y],
            )?;
            if sign.limit.is_nan() || sign.limit <= 0.0 {
                return Err(InputError::new(format!(
                    "speed limits must be > 0 m/s (infinite: no limit), got {}",
                    sign.limit
                )));
            }
        }
        for line in &stop_lines {
            finite("stop lines", &[line.a.x, line.a.y, line.b.x, line.b.y])?;
            if let Control::Crossing { first, count } = line.control {
                if first as usize + count as usize > walkers.len() || count == 0 {
                    return Err(InputError::new(format!(
                        "a crossing's pedestrians {first} .. {} must be among the road's {}, \
                         at least one",
                        first as usize + count as usize,
                        walkers.len()
                    )));
                }
            }
            if let Control::Light(t) = line.control {
                let phases = [t.green, t.yellow, t.red, t.offset];
                if phases.iter().any(|p| !p.is_finite())
                    || [t.green, t.yellow, t.red].iter().any(|&p| p < 0.0)
                    || t.green + t.yellow + t.red <= 0.0
                {
                    return Err(InputError::new(format!(
                        "a light's green, yellow and red must be finite seconds >= 0 with a \
                         cycle > 0 and its offset finite, got {phases:?}"
                    )));
                }
            }
        }
        for w in &walkers {
            finite("pedestrian paths", &[w.from.x, w.from.y, w.to.x, w.to.y])?;
            if !(w.speed.is_finite() && w.speed > 0.0) {
                return Err(InputError::new(format!(
                    "pedestrian speed must be finite and > 0 m/s, got {}",
                    w.speed
                )));
            }
            if !(w.wait.is_finite() && w.wait >= 0.0 && w.offset.is_finite()) {
                return Err(InputError::new(format!(
                    "pedestrian wait must be finite seconds >= 0 and the offset finite, got \
                     {} and {}",
                    w.wait, w.offset
                )));
            }
            if !(w.radius.is_finite() && w.radius >= 0.0) {
                return Err(InputError::new(format!(
                    "pedestrian radius must be finite metres >= 0, got {}",
                    w.radius
                )));
            }
            if w.from == w.to {
                return Err(InputError::new(
                    "a pedestrian must walk somewhere: its path's ends are the same point",
                ));
            }
        }
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(InputError::new(format!(
                "the speeding tolerance must be finite m/s >= 0, got {tolerance}"
            )));
        }
        let reaches = walkers
            .iter()
            .map(|w| {
                (
                    (w.from + w.to) * 0.5,
                    (w.to - w.from).length() * 0.5 + w.radius,
                )
            })
            .collect();
        Ok(Self {
            limits,
            stop_lines,
            walkers,
            reaches,
            tolerance,
        })
    }

    /// Speed-limit signs, in driving order.
    pub fn limits(&self) -> &[LimitSign] {
        &self.limits
    }

    /// Stop lines, in driving order.
    pub fn stop_lines(&self) -> &[StopLine] {
        &self.stop_lines
    }

    /// Pedestrians.
    pub fn walkers(&self) -> &[Walker] {
        &self.walkers
    }

    /// Speed above a limit that is not yet speeding (m/s).
    pub fn tolerance(&self) -> f32 {
        self.tolerance
    }

    /// Updates `state` for a step in which the car's front moved from `front_from` to
    /// `front_to`, ending at `speed` (m/s) after `moved` metres, at time `t` (s, after the
    /// step), its box of half extents `half` at `pose`. Returns whether the car hit a
    /// pedestrian (its run then ends).
    #[allow(clippy::too_many_arguments)]
    pub fn after_move(
        &self,
        state: &mut RuleState,
        front_from: Vec2,
        front_to: Vec2,
        speed: f32,
        moved: f64,
        t: f64,
        position: Vec2,
        rotation: Vec2,
        half: Vec2,
    ) -> bool {
        while let Some(sign) = self.limits.get(state.next_limit as usize) {
            if !segments_cross(front_from, front_to, sign.a, sign.b) {
                break;
            }
            state.limit = sign.limit;
            state.next_limit += 1;
        }
        let infractions = &mut state.infractions;
        if speed > state.limit + self.tolerance {
            infractions.speeding_steps += 1;
            infractions.speeding_distance += moved;
            infractions.speeding_excess = infractions
                .speeding_excess
                .max(speed as f64 - state.limit as f64);
        }
        if let Some(line) = self.stop_lines.get(state.next_stop as usize) {
            if line.control == Control::StopSign
                && speed < STOPPED_SPEED
                && distance_to_segment(front_to, line.a, line.b) <= STOP_REACH
            {
                state.stopped = true;
            }
            if segments_cross(front_from, front_to, line.a, line.b) {
                match self.signal(line, t) {
                    Signal::Red => infractions.red_lights += 1,
                    Signal::Stop if !state.stopped => infractions.stop_signs += 1,
                    _ => {}
                }
                state.next_stop += 1;
                state.stopped = false;
            }
        }
        let hit = self
            .walkers_near(position, half.length())
            .any(|w| disc_touches_box(w.position(t), w.radius, position, rotation, half));
        if hit {
            infractions.pedestrians_hit += 1;
        }
        hit
    }

    /// The next stop line within `range` of the car's front, with what stands there at
    /// time `t` for this car (a stop sign it has stood still at is [`Signal::Cleared`]:
    /// a network knows no more than its inputs, so it is told), as `(distance, signal)`.
    pub fn next_stop_line(
        &self,
        state: &RuleState,
        front: Vec2,
        t: f64,
        range: f32,
    ) -> Option<(f32, Signal)> {
        let line = self.stop_lines.get(state.next_stop as usize)?;
        let d = distance_to_segment(front, line.a, line.b);
        if d > range {
            return None;
        }
        let signal = match self.signal(line, t) {
            Signal::Stop if state.stopped => Signal::Cleared,
            signal => signal,
        };
        Some((d, signal))
    }

    /// The nearest pedestrian hit by the ray from `origin` along `direction` within
    /// `range` at time `t`, as a distance in units of `direction` (like a parry cast);
    /// `range` when none is.
    pub fn cast_walkers(&self, origin: Vec2, direction: Vec2, range: f32, t: f64) -> f32 {
        self.walkers_near(origin, range).fold(range, |best, w| {
            ray_disc(origin, direction, w.position(t), w.radius).map_or(best, |d| best.min(d))
        })
    }

    /// Whether any walker can come within `distance` of `point`.
    pub fn any_walker_near(&self, point: Vec2, distance: f32) -> bool {
        self.walkers_near(point, distance).next().is_some()
    }

    /// The walkers that can come within `distance` of `point`, wherever they are on
    /// their paths (a superset of those that are: the test is on the path's extent).
    fn walkers_near(&self, point: Vec2, distance: f32) -> impl Iterator<Item = &Walker> + '_ {
        self.walkers
            .iter()
            .zip(&self.reaches)
            .filter(move |(_, &(centre, reach))| {
                let within = distance + reach;
                (centre - point).length_squared() <= within * within
            })
            .map(|(w, _)| w)
    }
}

/// Writes the stop-line channel ([`STOP_LINE_INPUTS`] values) of a car that sees
/// `line` (from [`Rules::next_stop_line`]) with sensors of `range`: the distance over the
/// range (1: none within range), then red, yellow, green, stop sign, occupied crossing
/// one-hot; a stop sign the car has stood still at and a crossing nobody walks on read as
/// none of them, at their distance.
pub fn stop_line_inputs(line: Option<(f32, Signal)>, range: f32, out: &mut [f32]) {
    out[..STOP_LINE_INPUTS].fill(0.0);
    match line {
        None => out[0] = 1.0,
        Some((d, signal)) => {
            out[0] = d / range;
            let k = match signal {
                Signal::Red => Some(1),
                Signal::Yellow => Some(2),
                Signal::Green => Some(3),
                Signal::Stop => Some(4),
                Signal::Occupied => Some(5),
                Signal::Cleared | Signal::Clear => None,
            };
            if let Some(k) = k {
                out[k] = 1.0;
            }
        }
    }
}

/// Distance from `p` to the segment `a b` (m), in f64 and back.
pub fn distance_to_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let (px, py) = (p.x as f64 - a.x as f64, p.y as f64 - a.y as f64);
    let (dx, dy) = (b.x as f64 - a.x as f64, b.y as f64 - a.y as f64);
    let length2 = dx * dx + dy * dy;
    let s = if length2 > 0.0 {
        ((px * dx + py * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (px - s * dx, py - s * dy);
    (ex * ex + ey * ey).sqrt() as f32
}

/// Where the ray `origin + s · direction` (s >= 0) first meets the disc of `radius` at
/// `centre`, as `s`; 0 when the origin is inside it.
pub fn ray_disc(origin: Vec2, direction: Vec2, centre: Vec2, radius: f32) -> Option<f32> {
    let (mx, my) = (
        origin.x as f64 - centre.x as f64,
        origin.y as f64 - centre.y as f64,
    );
    let (dx, dy) = (direction.x as f64, direction.y as f64);
    let r = radius as f64;
    let c = mx * mx + my * my - r * r;
    if c <= 0.0 {
        return Some(0.0);
    }
    let a = dx * dx + dy * dy;
    let b = mx * dx + my * dy;
    if b >= 0.0 || a == 0.0 {
        return None;
    }
    let discriminant = b * b - a * c;
    if discriminant < 0.0 {
        return None;
    }
    Some(((-b - discriminant.sqrt()) / a) as f32)
}

/// Whether the disc of `radius` at `centre` touches the box of half extents `half`
/// centred at `position`, its x axis along the unit vector `rotation` (cos, sin).
pub fn disc_touches_box(
    centre: Vec2,
    radius: f32,
    position: Vec2,
    rotation: Vec2,
    half: Vec2,
) -> bool {
    let (dx, dy) = (
        centre.x as f64 - position.x as f64,
        centre.y as f64 - position.y as f64,
    );
    let (c, s) = (rotation.x as f64, rotation.y as f64);
    let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
    let (hx, hy) = (half.x as f64, half.y as f64);
    let (ex, ey) = (lx - lx.clamp(-hx, hx), ly - ly.clamp(-hy, hy));
    let r = radius as f64;
    ex * ex + ey * ey <= r * r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f32, y: f32) -> Vec2 {
        Vec2::new(x, y)
    }

    #[test]
    fn a_light_cycles_green_yellow_red_from_its_offset() {
        let light = LightTiming {
            green: 10.0,
            yellow: 3.0,
            red: 5.0,
            offset: 2.0,
        };
        let at = |t: f64| light.signal(t);
        assert_eq!(at(0.0), Signal::Green);
        assert_eq!(at(7.99), Signal::Green);
        assert_eq!(at(8.0), Signal::Yellow);
        assert_eq!(at(10.99), Signal::Yellow);
        assert_eq!(at(11.0), Signal::Red);
        assert_eq!(at(15.99), Signal::Red);
        assert_eq!(at(16.0), Signal::Green);
        assert_eq!(at(18.0 * 7.0 + 9.0), Signal::Yellow);
        assert_eq!(at(-1.0), Signal::Green);
        assert_eq!(at(-3.5), Signal::Red);
    }

    #[test]
    fn a_pedestrian_waits_walks_waits_and_walks_back() {
        let w = Walker {
            from: v(0.0, 0.0),
            to: v(0.0, 8.0),
            speed: 2.0,
            wait: 3.0,
            offset: 0.0,
            radius: 0.3,
        };
        assert_eq!(w.position(0.0), v(0.0, 0.0));
        assert_eq!(w.position(3.0), v(0.0, 0.0));
        assert_eq!(w.position(5.0), v(0.0, 4.0));
        assert_eq!(w.position(7.0), v(0.0, 8.0));
        assert_eq!(w.position(9.5), v(0.0, 8.0));
        assert_eq!(w.position(11.0), v(0.0, 6.0));
        assert_eq!(w.position(12.0), v(0.0, 4.0));
        assert_eq!(w.position(14.0), v(0.0, 0.0));
        assert_eq!(w.position(14.0 + 3.0 + 1.0), v(0.0, 2.0));
    }

    #[test]
    fn a_ray_meets_a_disc_where_the_geometry_says() {
        let d = ray_disc(v(0.0, 0.0), v(1.0, 0.0), v(10.0, 0.0), 0.5).unwrap();
        assert_eq!(d, 9.5);
        let d = ray_disc(v(0.0, 0.0), v(1.0, 0.0), v(10.0, 0.3), 0.5).unwrap();
        assert!((d - (10.0 - (0.25f32 - 0.09).sqrt())).abs() < 1e-6);
        assert_eq!(ray_disc(v(0.0, 0.0), v(1.0, 0.0), v(10.0, 0.6), 0.5), None);
        assert_eq!(ray_disc(v(0.0, 0.0), v(-1.0, 0.0), v(10.0, 0.0), 0.5), None);
        assert_eq!(
            ray_disc(v(10.2, 0.0), v(1.0, 0.0), v(10.0, 0.0), 0.5),
            Some(0.0)
        );
    }

    #[test]
    fn a_disc_touches_a_turned_box_only_when_it_reaches_it() {
        let half = v(2.0, 1.0);
        let north = v(0.0, 1.0);
        // The box turned to the north spans x in [-1, 1], y in [-2, 2].
        assert!(disc_touches_box(v(1.4, 0.0), 0.5, v(0.0, 0.0), north, half));
        assert!(!disc_touches_box(
            v(1.6, 0.0),
            0.5,
            v(0.0, 0.0),
            north,
            half
        ));
        assert!(disc_touches_box(v(0.0, 2.4), 0.5, v(0.0, 0.0), north, half));
        assert!(!disc_touches_box(
            v(0.0, 2.6),
            0.5,
            v(0.0, 0.0),
            north,
            half
        ));
    }

    #[test]
    fn bad_rules_are_refused_naming_what_is_wrong() {
        let light = |g: f64, y: f64, r: f64| StopLine {
            a: v(0.0, 0.0),
            b: v(0.0, 1.0),
            control: Control::Light(LightTiming {
                green: g,
                yellow: y,
                red: r,
                offset: 0.0,
            }),
        };
        let err = |r: Result<Rules>| r.unwrap_err().0;
        assert!(
            err(Rules::new(vec![], vec![light(-1.0, 3.0, 2.0)], vec![], 0.0)).contains("green")
        );
        assert!(err(Rules::new(vec![], vec![light(0.0, 0.0, 0.0)], vec![], 0.0)).contains("cycle"));
        let sign = LimitSign {
            a: v(0.0, 0.0),
            b: v(0.0, 1.0),
            limit: 0.0,
        };
        assert!(err(Rules::new(vec![sign], vec![], vec![], 0.0)).contains("speed limits"));
        let walker = Walker {
            from: v(0.0, 0.0),
            to: v(0.0, 1.0),
            speed: 0.0,
            wait: 1.0,
            offset: 0.0,
            radius: 0.3,
        };
        assert!(err(Rules::new(vec![], vec![], vec![walker], 0.0)).contains("pedestrian speed"));
        assert!(err(Rules::new(vec![], vec![], vec![], -1.0)).contains("tolerance"));
    }
}
