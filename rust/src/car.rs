//! The car model, a kinematic bicycle: throttle and steer in [-1, 1] become the body's
//! velocities.
//!
//! Commands are clamped to [-1, 1] and rounded to steps of 1/127 ([`command`]).
//!
//! The car is a kinematic rapier body; each step this model turns the driver's commands and
//! the current velocity into the next linear and angular velocity, and rapier integrates
//! the pose. The model, per step of `dt` seconds:
//!
//! * forward speed `v` (along the heading) changes by `throttle * engine_accel` when the
//!   throttle pushes the way the car moves (or the car is at rest), by
//!   `throttle * brake_accel` when it pushes against the motion, minus aerodynamic drag
//!   `engine_accel * v|v| / top_speed²` (so full throttle levels off at `top_speed`) and a
//!   rolling resistance `rolling_resistance` that never reverses the motion; reversing is
//!   capped at `reverse_speed`;
//! * the yaw rate follows the bicycle model `v tan(steer * max_steer_angle) / wheelbase`,
//!   positive steer turning right (clockwise), capped so that the centripetal acceleration
//!   `|v * yaw rate|` never exceeds `lateral_grip`: the grip caps the curvature, and a fast
//!   car understeers rather than slides;
//! * sideways speed is pulled towards zero by the tyres by at most `lateral_grip * dt`.
//!   With the cap above, a turn adds at most that much sideways speed per step, so the
//!   tyres take it all back and the car never slides (the term only matters for a start
//!   pose given with a sideways velocity, which gacar never does).

use crate::error::{InputError, Result};
use crate::geometry::Vec2;

/// Resolution of the driver's commands: throttle and steer act in steps of
/// `1 / COMMAND_LEVELS`, like an 8-bit actuator. Every command the car acts on is thus one
/// of 255 values, so the paper's replay data (every output of every car at every step)
/// is stored exactly in one byte per value, and replaying it gives the same run.
pub const COMMAND_LEVELS: f32 = 127.0;

/// The code of the command a car acts on for a driver output: the output clamped to
/// [-1, 1], in steps of `1 / COMMAND_LEVELS`, rounded to the nearest, from -127 to 127.
/// NaN (a network whose sums overflowed to ∞ − ∞) is code 0.
pub fn code(output: f32) -> i8 {
    if output.is_nan() {
        return 0;
    }
    let scaled = output.clamp(-1.0, 1.0) * COMMAND_LEVELS;
    // `scaled.round()` (half away from zero) without libm's call: for |scaled| <= 127 the
    // truncation toward zero and the remainder are exact.
    let whole = scaled as i32;
    let rest = scaled - whole as f32;
    (whole + i32::from(rest >= 0.5) - i32::from(rest <= -0.5)) as i8
}

/// The command a car acts on for a driver output: [`code`]`(output) / COMMAND_LEVELS`
/// (idempotent).
pub fn command(output: f32) -> f32 {
    code(output) as f32 / COMMAND_LEVELS
}

/// Physical parameters of a car. Units: metres, seconds, radians.
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(frozen, eq, get_all, name = "CarConfig", module = "gacar._core")
)]
#[derive(Clone, Debug, PartialEq)]
pub struct CarConfig {
    /// Length of the body box (m).
    pub length: f32,
    /// Width of the body box (m).
    pub width: f32,
    /// Distance between the axles, sets the turning circle (m).
    pub wheelbase: f32,
    /// Acceleration at full throttle from rest (m/s²).
    pub engine_accel: f32,
    /// Deceleration at full throttle against the motion (m/s²).
    pub brake_accel: f32,
    /// Speed where drag cancels full throttle (m/s).
    pub top_speed: f32,
    /// Highest backwards speed (m/s).
    pub reverse_speed: f32,
    /// Steering angle of the front wheels at |steer| = 1 (rad).
    pub max_steer_angle: f32,
    /// Largest sideways acceleration the tyres can give (m/s²).
    pub lateral_grip: f32,
    /// Constant deceleration of a rolling car (m/s²).
    pub rolling_resistance: f32,
}

impl Default for CarConfig {
    fn default() -> Self {
        Self {
            length: 4.4,
            width: 2.0,
            wheelbase: 2.6,
            engine_accel: 8.0,
            brake_accel: 12.0,
            top_speed: 25.0,
            reverse_speed: 5.0,
            max_steer_angle: 0.6,
            lateral_grip: 12.0,
            rolling_resistance: 0.5,
        }
    }
}

impl CarConfig {
    /// The parameters by name, in declaration order.
    pub fn fields(&self) -> [(&'static str, f32); 10] {
        [
            ("length", self.length),
            ("width", self.width),
            ("wheelbase", self.wheelbase),
            ("engine_accel", self.engine_accel),
            ("brake_accel", self.brake_accel),
            ("top_speed", self.top_speed),
            ("reverse_speed", self.reverse_speed),
            ("max_steer_angle", self.max_steer_angle),
            ("lateral_grip", self.lateral_grip),
            ("rolling_resistance", self.rolling_resistance),
        ]
    }

    /// Sets one parameter by name; an unknown name is an error listing the known ones.
    pub fn set(&mut self, name: &str, value: f32) -> Result<()> {
        let slot = match name {
            "length" => &mut self.length,
            "width" => &mut self.width,
            "wheelbase" => &mut self.wheelbase,
            "engine_accel" => &mut self.engine_accel,
            "brake_accel" => &mut self.brake_accel,
            "top_speed" => &mut self.top_speed,
            "reverse_speed" => &mut self.reverse_speed,
            "max_steer_angle" => &mut self.max_steer_angle,
            "lateral_grip" => &mut self.lateral_grip,
            "rolling_resistance" => &mut self.rolling_resistance,
            _ => {
                let known: Vec<&str> = self.fields().iter().map(|(n, _)| *n).collect();
                return Err(InputError::new(format!(
                    "unknown car parameter {name:?}; accepted: {}",
                    known.join(", ")
                )));
            }
        };
        *slot = value;
        Ok(())
    }

    /// Checks every parameter: all finite, all positive except `rolling_resistance` (≥ 0),
    /// and `max_steer_angle` below π/2.
    pub fn validate(&self) -> Result<()> {
        for (name, value) in self.fields() {
            let ok = if name == "rolling_resistance" {
                value.is_finite() && value >= 0.0
            } else {
                value.is_finite() && value > 0.0
            };
            if !ok {
                let range = if name == "rolling_resistance" {
                    ">= 0"
                } else {
                    "> 0"
                };
                return Err(InputError::new(format!(
                    "car parameter {name} must be finite and {range}, got {value:?}"
                )));
            }
        }
        if self.max_steer_angle >= std::f32::consts::FRAC_PI_2 {
            return Err(InputError::new(format!(
                "car parameter max_steer_angle must be below pi/2 rad, got {}",
                self.max_steer_angle
            )));
        }
        Ok(())
    }
}

/// A car model ready to drive: its parameters and the tangent of the front wheels' angle
/// for every steering command, computed once with the very expression a step would
/// evaluate (`(steer * max_steer_angle).tan()`), so that a step looks the tangent up
/// instead of calling libm's `tanf` (the same bits: a command is one of 255 values).
#[derive(Clone, Debug)]
pub struct CarModel {
    config: CarConfig,
    /// `tangents[code + 127]`: the tangent of command [`code`]'s steering angle.
    tangents: [f32; 255],
}

impl CarModel {
    /// The model of a car with these (validated) parameters.
    pub fn new(config: CarConfig) -> Self {
        let levels = COMMAND_LEVELS as i32;
        let mut tangents = [0.0; 255];
        for (slot, code) in tangents.iter_mut().zip(-levels..=levels) {
            let steer = code as f32 / COMMAND_LEVELS;
            *slot = (steer * config.max_steer_angle).tan();
        }
        Self { config, tangents }
    }

    /// The car's parameters.
    pub fn config(&self) -> &CarConfig {
        &self.config
    }

    /// The next linear velocity (world frame) and yaw rate of a car heading along the unit
    /// vector `forward` at `velocity`, driven by `throttle` and `steer` (made [`command`]s)
    /// for `dt` seconds.
    pub fn drive(
        &self,
        forward: Vec2,
        velocity: Vec2,
        throttle: f32,
        steer: f32,
        dt: f32,
    ) -> (Vec2, f32) {
        let car = &self.config;
        let throttle = command(throttle);
        let tangent = self.tangents[(i32::from(code(steer)) + COMMAND_LEVELS as i32) as usize];
        let left = Vec2::new(-forward.y, forward.x);
        let mut speed = velocity.dot(forward);
        let mut slip = velocity.dot(left);

        let pushes_along = speed == 0.0 || (throttle > 0.0) == (speed > 0.0);
        let push = if pushes_along {
            car.engine_accel
        } else {
            car.brake_accel
        };
        let drag = car.engine_accel * speed * speed.abs() / (car.top_speed * car.top_speed);
        speed += (throttle * push - drag) * dt;
        speed -= speed.signum() * (car.rolling_resistance * dt).min(speed.abs());
        speed = speed.max(-car.reverse_speed);

        let grip = car.lateral_grip * dt;
        slip -= slip.clamp(-grip, grip);

        let mut yaw_rate = -speed * tangent / car.wheelbase;
        if speed != 0.0 {
            let limit = car.lateral_grip / speed.abs();
            yaw_rate = yaw_rate.clamp(-limit, limit);
        }
        (forward * speed + left * slip, yaw_rate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f32 = 1.0 / 50.0;

    fn run(car: &CarConfig, throttle: f32, steer: f32, steps: usize) -> (Vec2, f32) {
        let model = CarModel::new(car.clone());
        let (mut v, mut w, mut h) = (Vec2::ZERO, 0.0, 0.0f32);
        for _ in 0..steps {
            (v, w) = model.drive(Vec2::new(h.cos(), h.sin()), v, throttle, steer, DT);
            h += w * DT;
        }
        (v, w)
    }

    #[test]
    fn full_throttle_levels_off_near_top_speed() {
        let car = CarConfig::default();
        let (v, _) = run(&car, 1.0, 0.0, 50 * 60);
        assert!(
            v.length() > 0.9 * car.top_speed && v.length() < car.top_speed,
            "{v:?}"
        );
    }

    #[test]
    fn reverse_is_capped() {
        let car = CarConfig::default();
        let (v, _) = run(&car, -1.0, 0.0, 50 * 20);
        assert!(v.x < 0.0 && -v.x <= car.reverse_speed + 1e-5, "{v:?}");
    }

    #[test]
    fn positive_steer_turns_right() {
        let car = CarConfig::default();
        let (_, w) = run(&car, 0.5, 1.0, 100);
        assert!(w < 0.0, "right turn must be clockwise, yaw rate {w}");
        let (_, w) = run(&car, 0.5, -1.0, 100);
        assert!(w > 0.0);
    }

    #[test]
    fn a_resting_car_with_no_throttle_stays_put() {
        let car = CarConfig::default();
        let (v, w) = run(&car, 0.0, 1.0, 100);
        assert_eq!((v, w), (Vec2::ZERO, 0.0));
    }

    #[test]
    fn commands_are_clamped_and_rounded_to_127ths() {
        assert_eq!(command(2.0), 1.0);
        assert_eq!(command(-7.0), -1.0);
        assert_eq!(command(0.003), 0.0);
        assert_eq!(command(f32::NAN), 0.0);
        assert_eq!((code(1.0), code(-1.0), code(0.5)), (127, -127, 64));
        assert_eq!(command(0.5), 64.0 / 127.0);
        for k in -127..=127 {
            let level = k as f32 / COMMAND_LEVELS;
            assert_eq!(command(level), level, "not idempotent at {k}");
        }
    }

    #[test]
    fn codes_round_half_away_from_zero_as_f32_round_does() {
        let halves = (-254..=254).map(|k| k as f32 / 254.0);
        let near_halves = (-254..=254).flat_map(|k| {
            let x = (k as f32 + 0.5) / COMMAND_LEVELS;
            [x.next_down(), x, x.next_up()]
        });
        let spread = (0..200_001).map(|k| (k as f32 - 100_000.0) / 90_000.0);
        for output in halves.chain(near_halves).chain(spread).chain([0.0, -0.0]) {
            let want = (output.clamp(-1.0, 1.0) * COMMAND_LEVELS).round() as i8;
            assert_eq!(code(output), want, "{output:e}");
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let mut car = CarConfig::default();
        car.set("top_speed", -1.0).unwrap();
        assert!(car.validate().unwrap_err().0.contains("top_speed"));
        assert!(car.set("wings", 1.0).unwrap_err().0.contains("accepted"));
    }
}
