//! Output intervals that may be as short as one step: the in-run analysis (`run.analyze_every`
//! and the costlier parts' own intervals) is given in the scene's time unit or as "N steps",
//! and resolved here to a whole number of steps, refusing one below a step.

use super::{Scene, SceneError};
use bnp_analysis::timeline::Part;
use serde::{Deserialize, Serialize};

/// An interval in the scene's time unit (cycles, or t0 without vibration), or in steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Interval {
    /// In the scene's unit.
    Time(f64),
    /// In steps.
    Steps(u64),
}

impl Serialize for Interval {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            Interval::Time(t) => s.serialize_f64(t),
            Interval::Steps(1) => s.serialize_str("1 step"),
            Interval::Steps(n) => s.serialize_str(&format!("{n} steps")),
        }
    }
}

impl<'de> Deserialize<'de> for Interval {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f64),
            Text(String),
        }
        match Raw::deserialize(d)? {
            Raw::Number(t) => Ok(Interval::Time(t)),
            Raw::Text(text) => parse_steps(&text).map(Interval::Steps).ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "`{text}` is not an interval: give a number (in cycles, or t0 without vibration) or \"N steps\" (\"1 step\" for every step)"
                ))
            }),
        }
    }
}

/// "1 step", "10 steps" -> the count.
fn parse_steps(text: &str) -> Option<u64> {
    let (count, unit) = text.trim().split_once(char::is_whitespace)?;
    let count: u64 = count.parse().ok()?;
    (matches!(unit.trim(), "step" | "steps") && count > 0).then_some(count)
}

/// A resolved interval: every n steps, or at each multiple of a time (t0), at the step a
/// snapshot of that time would be written (the first with t + dt/2 past it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Every {
    /// Every n steps.
    Steps(u64),
    /// At each multiple of this time, t0.
    Time(f64),
}

impl Every {
    /// Whether the state after `step` (at time `t`, steps of `dt`) is due.
    pub fn due(&self, step: u64, t: f64, dt: f64) -> bool {
        step > 0
            && match *self {
                Every::Steps(n) => step.is_multiple_of(n),
                Every::Time(tau) => ((t + 0.5 * dt) / tau).floor() > ((t - 0.5 * dt) / tau).floor(),
            }
    }
}

impl Interval {
    /// The interval of scene key `key` resolved for steps of `dt` (`unit`: the scene's time
    /// unit in t0, named `unit_name`); one below a step is refused with the smallest there is.
    pub fn resolve(
        &self,
        key: &str,
        unit: f64,
        unit_name: &str,
        dt: f64,
    ) -> Result<Every, SceneError> {
        match *self {
            Interval::Steps(n) => Ok(Every::Steps(n)),
            Interval::Time(t) => {
                if !(t.is_finite() && t * unit >= dt * (1.0 - 1e-9)) {
                    return Err(SceneError::Invalid {
                        key: key.into(),
                        message: format!(
                            "{t} {unit_name} is below one step (dt = {dt:e} t0 = {:e} {unit_name}); give at least that, or \"1 step\"",
                            dt / unit
                        ),
                    });
                }
                Ok(Every::Time(t * unit))
            }
        }
    }
}

/// When each part of the in-run analysis is computed: (part, interval), in
/// `Part::ALL` order; empty when the scene asks for none.
pub fn analysis_plan(scene: &Scene, dt: f64) -> Result<Vec<(Part, Every)>, SceneError> {
    let run = &scene.run;
    let mut parts = Vec::new();
    for (k, name) in run.analyses.iter().enumerate() {
        let part = Part::parse(name).map_err(|message| SceneError::Invalid {
            key: format!("run.analyses[{k}]"),
            message,
        })?;
        if parts.contains(&part) {
            return Err(SceneError::Invalid {
                key: format!("run.analyses[{k}]"),
                message: format!("`{name}` is listed twice"),
            });
        }
        parts.push(part);
    }
    let Some(every) = run.analyze_every else {
        if !parts.is_empty() {
            return Err(SceneError::Invalid {
                key: "run.analyze_every".into(),
                message: "run.analyses is given but not how often: set run.analyze_every (cycles, t0 without vibration, or \"N steps\")".into(),
            });
        }
        return Ok(Vec::new());
    };
    if parts.is_empty() {
        return Err(SceneError::Invalid {
            key: "run.analyses".into(),
            message: format!(
                "run.analyze_every is set but no analysis is named; list some of {}",
                Part::ALL.map(Part::name).join(", ")
            ),
        });
    }
    let unit = scene.time_unit();
    let unit_name = scene.time_unit_name();
    let own = [
        (Part::Pdf, "run.pdf_every", run.pdf_every),
        (Part::Mst, "run.mst_every", run.mst_every),
        (
            Part::Correlation,
            "run.correlation_every",
            run.correlation_every,
        ),
        (Part::Length, "run.length_every", run.length_every),
    ];
    let base = every.resolve("run.analyze_every", unit, unit_name, dt)?;
    let mut plan = Vec::new();
    for part in Part::ALL.into_iter().filter(|p| parts.contains(p)) {
        let steps = match own.iter().find(|(p, _, _)| *p == part) {
            Some((_, key, Some(interval))) => interval.resolve(key, unit, unit_name, dt)?,
            _ => base,
        };
        plan.push((part, steps));
    }
    for (part, key, interval) in own {
        if interval.is_some() && !parts.contains(&part) {
            return Err(SceneError::Invalid {
                key: key.into(),
                message: format!("is set but `{}` is not in run.analyses", part.name()),
            });
        }
    }
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_read_as_numbers_or_steps_and_refuse_less_than_a_step() {
        #[derive(Deserialize)]
        struct T {
            every: Interval,
        }
        let read = |text: &str| toml::from_str::<T>(text).map(|t| t.every);
        assert_eq!(read("every = 0.01").unwrap(), Interval::Time(0.01));
        assert_eq!(read("every = \"1 step\"").unwrap(), Interval::Steps(1));
        assert_eq!(read("every = \"25 steps\"").unwrap(), Interval::Steps(25));
        let err = read("every = \"0 steps\"").err().unwrap().to_string();
        assert!(err.contains("\"N steps\""), "{err}");
        assert!(read("every = \"often\"").is_err());
        let dt = 2e-4;
        let every = Interval::Time(0.02).resolve("k", 1.0, "t0", dt).unwrap();
        let due: Vec<u64> = (0..=300)
            .filter(|&n| every.due(n, n as f64 * dt, dt))
            .collect();
        assert_eq!(due, [100, 200, 300]);
        let every = Interval::Steps(7).resolve("k", 1.0, "t0", dt).unwrap();
        assert_eq!((0..=20).filter(|&n| every.due(n, 0.0, dt)).count(), 2);
        let err = Interval::Time(1e-5)
            .resolve("run.analyze_every", 1.0, "t0", dt)
            .unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("run.analyze_every") && text.contains("below one step"),
            "{text}"
        );
    }
}
