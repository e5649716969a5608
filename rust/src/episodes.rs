//! The transitions of Gymnasium's environments (`gacar.envs`): each car's reward, episode
//! ends and `info` values of a step, from its measurements and the running totals of its
//! episode (which the caller keeps between steps).
//!
//! Computed in the call that steps the cars, so that a vector env's step is one call and
//! a few arrays instead of the sixteen measurement arrays and a dozen numpy operations
//! over them. The arithmetic is the numpy expressions it replaces, operation by operation
//! on IEEE-754 doubles (Rust never fuses a multiply and an add), so the values are the
//! same bits:
//!
//! - reward `= checkpoint_reward · (score − score before) − crash_penalty · [crashed in
//!   this step]`, then `+ penalty · (count − count before)` for each reported infraction
//!   in turn (roads with rules);
//! - terminated `=` crashed or finished (a finite finish time); truncated `=` stopped and
//!   not terminated;
//! - `info`: the checkpoint score, progress `= checkpoints passed / checkpoints`, the
//!   finish time (∞ until reached, where the measurement says NaN) and, on roads with
//!   rules, the reported infractions as floats.
//!
//! A car restarted in the step begins a new episode: its totals are zero, its reward 0,
//! neither ended; its `info` is its fresh measurement's (the start values).

use crate::shard::{seconds, Measurement};

/// Infractions a step's reward and `info` report, in this order (`gacar.rules.
/// REPORTED_INFRACTIONS`).
pub const REPORTED_INFRACTIONS: [&str; 4] = [
    "red_lights",
    "stop_signs",
    "pedestrians_hit",
    "speeding_time",
];

/// What a step's reward counts.
#[derive(Clone, Debug, PartialEq)]
pub struct Scoring {
    /// Reward per point of checkpoint score gained.
    pub checkpoint_reward: f64,
    /// Subtracted on the step a car crashes.
    pub crash_penalty: f64,
    /// Reward per unit of each reported infraction; empty on roads without rules, where
    /// `info` has no infractions either.
    pub penalties: Vec<f64>,
    /// Checkpoints of the track, the denominator of progress.
    pub checkpoints: usize,
}

/// Every car's running totals of its episode, as the last step left them: changed in
/// place by [`transitions`].
pub struct Totals<'a> {
    /// Checkpoint score.
    pub score: &'a mut [f64],
    /// Crashed.
    pub crashed: &'a mut [bool],
    /// Reported infractions, one row of all the cars per penalty of the scoring.
    pub broken: &'a mut [f64],
}

/// One step's transitions of every car, in car order.
#[derive(Debug, PartialEq)]
pub struct Transitions {
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Episodes ended by a crash or the finish.
    pub terminated: Vec<bool>,
    /// Episodes ended by the time limit.
    pub truncated: Vec<bool>,
    /// `info` values by key, `(name, one value per car)`.
    pub info: Vec<(&'static str, Vec<f64>)>,
}

/// The reported infractions of `m` as floats, in [`REPORTED_INFRACTIONS`]' order.
fn reported(m: &Measurement) -> [f64; 4] {
    let broken = &m.infractions;
    [
        f64::from(broken.red_lights),
        f64::from(broken.stop_signs),
        f64::from(broken.pedestrians_hit),
        seconds(broken.speeding_steps),
    ]
}

/// The transitions of the step that led to `measurements` and `done` (stopped) for every
/// car, the cars with `restarted` set having begun a new episode in it; `totals` move on
/// to this step's.
pub fn transitions(
    scoring: &Scoring,
    measurements: &[Measurement],
    done: &[bool],
    restarted: &[bool],
    totals: Totals<'_>,
) -> Transitions {
    let n = measurements.len();
    let penalties = &scoring.penalties;
    assert!(
        penalties.len() <= REPORTED_INFRACTIONS.len() && totals.broken.len() == penalties.len() * n
    );
    let infractions = if penalties.is_empty() {
        0
    } else {
        REPORTED_INFRACTIONS.len()
    };
    let mut rewards = vec![0.0; n];
    let (mut terminated, mut truncated) = (vec![false; n], vec![false; n]);
    let mut columns: Vec<Vec<f64>> = (0..3 + infractions).map(|_| vec![0.0; n]).collect();
    let checkpoints = scoring.checkpoints as f64;
    for (i, m) in measurements.iter().enumerate() {
        columns[0][i] = m.checkpoint_score;
        columns[1][i] = f64::from(m.checkpoints_passed) / checkpoints;
        columns[2][i] = if m.finish_time.is_nan() {
            f64::INFINITY
        } else {
            m.finish_time
        };
        let now = if infractions > 0 {
            reported(m)
        } else {
            [0.0; 4]
        };
        for (j, column) in columns[3..].iter_mut().enumerate() {
            column[i] = now[j];
        }
        if restarted[i] {
            // A new episode: zero totals, reward 0, not ended (the outputs' initial values).
            totals.score[i] = 0.0;
            totals.crashed[i] = false;
            for j in 0..penalties.len() {
                totals.broken[j * n + i] = 0.0;
            }
            continue;
        }
        let crash_step = m.crashed && !totals.crashed[i];
        let mut reward = scoring.checkpoint_reward * (m.checkpoint_score - totals.score[i])
            - scoring.crash_penalty * f64::from(u8::from(crash_step));
        for (j, &penalty) in penalties.iter().enumerate() {
            let before = &mut totals.broken[j * n + i];
            reward += penalty * (now[j] - *before);
            *before = now[j];
        }
        totals.score[i] = m.checkpoint_score;
        totals.crashed[i] = m.crashed;
        rewards[i] = reward;
        terminated[i] = m.crashed || m.finish_time.is_finite();
        truncated[i] = done[i] && !terminated[i];
    }
    let keys = ["checkpoint_score", "progress", "finish_time"];
    let names = keys.iter().chain(&REPORTED_INFRACTIONS[..infractions]);
    Transitions {
        rewards,
        terminated,
        truncated,
        info: names.copied().zip(columns).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measurement(score: f64, passed: u32, crashed: bool, finish_time: f64) -> Measurement {
        Measurement {
            checkpoint_score: score,
            checkpoints_passed: passed,
            crashed,
            finish_time,
            ..Measurement::default()
        }
    }

    #[test]
    fn rewards_count_the_score_gained_the_crash_step_and_the_infractions_added() {
        let mut ran = measurement(7.5, 3, true, f64::NAN);
        ran.infractions.red_lights = 2;
        ran.infractions.speeding_steps = 25;
        let cars = [
            ran,
            measurement(4.0, 2, false, 12.5),
            measurement(1.0, 1, true, f64::NAN),
            measurement(0.0, 0, false, f64::NAN),
        ];
        let scoring = Scoring {
            checkpoint_reward: 2.0,
            crash_penalty: 10.0,
            penalties: vec![-50.0, -50.0, -100.0, -5.0],
            checkpoints: 4,
        };
        let mut score = [5.0, 4.0, 1.0, 9.0];
        let mut crashed = [false, false, true, true];
        let mut broken = [0.0; 16];
        broken[0] = 1.0; // car 0 had run one red light
        let done = [true, true, true, true];
        let restarted = [false, false, false, true];
        let totals = Totals {
            score: &mut score,
            crashed: &mut crashed,
            broken: &mut broken,
        };
        let out = transitions(&scoring, &cars, &done, &restarted, totals);
        // Car 0: 2 · 2.5 − 10 (crashed now) − 50 · 1 (one more red light) − 5 · 0.5 s.
        assert_eq!(out.rewards, [5.0 - 10.0 - 50.0 - 2.5, 0.0, 0.0, 0.0]);
        assert_eq!(out.terminated, [true, true, true, false]);
        assert_eq!(out.truncated, [false, false, false, false]);
        assert_eq!(score, [7.5, 4.0, 1.0, 0.0]);
        assert_eq!(crashed, [true, false, true, false]);
        assert_eq!(broken[0], 2.0);
        assert_eq!(broken[12], 0.5);
        assert_eq!(out.info[1], ("progress", vec![0.75, 0.5, 0.25, 0.0]));
        assert_eq!(out.info[2].1[1], 12.5);
        assert_eq!(out.info[2].1[0], f64::INFINITY);
        assert_eq!(out.info[3], ("red_lights", vec![2.0, 0.0, 0.0, 0.0]));
        assert_eq!(out.info.len(), 7);
    }

    #[test]
    fn a_car_stopped_by_its_time_is_truncated_and_roads_without_rules_report_none() {
        let cars = [measurement(1.0, 1, false, f64::NAN)];
        let scoring = Scoring {
            checkpoint_reward: 1.0,
            crash_penalty: 1.0,
            penalties: Vec::new(),
            checkpoints: 2,
        };
        let (mut score, mut crashed) = ([0.0], [false]);
        let totals = Totals {
            score: &mut score,
            crashed: &mut crashed,
            broken: &mut [],
        };
        let out = transitions(&scoring, &cars, &[true], &[false], totals);
        assert_eq!((out.terminated[0], out.truncated[0]), (false, true));
        let keys: Vec<&str> = out.info.iter().map(|(k, _)| *k).collect();
        assert_eq!(keys, ["checkpoint_score", "progress", "finish_time"]);
    }
}
