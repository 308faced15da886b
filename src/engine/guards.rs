//! Runtime guards shared by both modes: a run that turns unphysical stops with the cause and
//! a fix instead of writing garbage. Checked every step: finite positions, particles inside
//! the container, overlaps below `run.max_overlap` (default [`crate::scene::OVERLAP_LIMIT`]); and, when
//! nothing drives the bed, that the mechanical energy does not grow. With `run.on_guard =
//! "warn"` every guard but a non-finite state records a [`GuardEvent`] and the run goes on.

use super::Engine;
use crate::boundary::Container;
use crate::boundary::{Boundary, BoundaryRole, BoundarySet, PlacedBoundary};
use crate::scene::{GuardAction, LoadedScene};
use rapier3d_f64::math::Vector;
use std::collections::HashSet;

/// Energy growth tolerated with nothing driving the bed, as a fraction of the energy above
/// the floor (every particle resting on the base), plus this much per particle, m0 g d0.
const ENERGY_GROWTH_FRACTION: f64 = 0.01;
const ENERGY_GROWTH_PER_PARTICLE: f64 = 1e-6;

/// How often (steps) the energy is summed: a blow-up grows exponentially, so a coarse check
/// catches it within a few hundred steps at little cost.
const ENERGY_CHECK_EVERY: u64 = 50;

/// A run that became unphysical; the message names the cause and a fix.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error("particle {id} has a non-finite position or velocity at t = {time:.6}: the integration blew up; lower run.dt or check kn and gamma_n")]
    /// A position or velocity became NaN or infinite.
    NonFinite {
        /// The particle.
        id: i64,
        /// When, t0.
        time: f64,
    },
    #[error("particle {id} left the container through the wall at t = {time:.6} (r = {r:.4}); lower run.dt or raise wall.kn")]
    /// A particle left the container sideways.
    Escaped {
        /// The particle.
        id: i64,
        /// When, t0.
        time: f64,
        /// Its distance from the axis, d0.
        r: f64,
    },
    #[error("particle {id} went through boundary `{boundary}` at t = {time:.6} (its centre is on the wrong side, at {x:.4?}); lower run.dt or raise boundary.{boundary}.kn")]
    /// A centre crossed a `[[boundary]]` of the scene.
    WentThrough {
        /// The particle.
        id: i64,
        /// When, t0.
        time: f64,
        /// The boundary's name.
        boundary: String,
        /// Its centre, d0.
        x: [f64; 3],
    },
    #[error("particle {id} fell through the base at t = {time:.6} (z = {z:.4}, base at {base:.4}); lower run.dt or raise wall.kn")]
    /// A particle went through the base.
    FellThrough {
        /// The particle.
        id: i64,
        /// When, t0.
        time: f64,
        /// Its height, d0.
        z: f64,
        /// The base's height, d0.
        base: f64,
    },
    #[error("contact {i}-{j} overlaps by {overlap:.4} d0 at t = {time:.6}, {:.0}% of the smaller radius (limit {:.0}%, run.max_overlap): the contact is too soft for this impact; raise contact.kn or wall.kn, or lower run.dt (or set run.on_guard = \"warn\" to record such events in events.csv and go on)", 100.0 * fraction, 100.0 * limit)]
    /// A contact overlapped by more than `run.max_overlap` of the smaller radius.
    DeepOverlap {
        /// One particle's id.
        i: i64,
        /// The other's id, or -1 (wall), -2 (base).
        j: i64,
        /// The overlap, d0.
        overlap: f64,
        /// The overlap over the smaller radius.
        fraction: f64,
        /// The limit, `run.max_overlap`.
        limit: f64,
        /// When, t0.
        time: f64,
    },
    #[error("body `{name}` has a non-finite position or velocity at t = {time:.6}: the integration blew up; lower run.dt or check the law's kn and gamma_n (body.{name}.kn)")]
    /// A body's state became NaN or infinite.
    BodyBlewUp {
        /// The body's name.
        name: String,
        /// When, t0.
        time: f64,
    },
    #[error("body `{name}` left the scene: its centre of mass {cause}")]
    /// A body's centre of mass crossed a boundary (the cause says which, as for a particle).
    BodyLeft {
        /// The body's name.
        name: String,
        /// The particle guard's message for its centre.
        cause: String,
        /// When, t0.
        time: f64,
    },
    #[error("mechanical energy grew from {start:.6e} to {now:.6e} m0 g d0 by t = {time:.6} with nothing driving the bed: the integration is unstable; lower run.dt")]
    /// The energy of an undriven bed grew.
    EnergyGrowth {
        /// Its energy at the start, m0 g d0.
        start: f64,
        /// Its energy now, m0 g d0.
        now: f64,
        /// When, t0.
        time: f64,
    },
}

/// The container's extent at one instant, for the per-particle position guard.
pub(super) struct Bounds<'a> {
    time: f64,
    base: f64,
    wall_top: f64,
    radius_sq: f64,
    /// The boundaries where they are (empty: the paper's container as `at` gives it).
    placed: Vec<PlacedBoundary>,
    /// Their names, in the same order.
    boundaries: &'a [Boundary],
}

impl Bounds<'_> {
    /// The time the bounds are at, t0.
    pub(super) fn time(&self) -> f64 {
        self.time
    }
}

impl Bounds<'static> {
    pub(super) fn at(container: &Container, time: f64) -> Bounds<'static> {
        Bounds {
            time,
            base: container.base_z(time),
            wall_top: container.wall_span(time).1,
            radius_sq: container.radius * container.radius,
            placed: Vec::new(),
            boundaries: &[],
        }
    }
}

impl<'a> Bounds<'a> {
    /// The bounds of a set of boundaries: each boundary's side, where it is at `time` (the
    /// paper's base and wall report a particle fallen through or escaped, as `at` does).
    pub(super) fn of_boundaries(set: &'a BoundarySet, time: f64) -> Bounds<'a> {
        if let Some(container) = set.container() {
            // The paper's container: its analytic check, a few multiplications a particle.
            return Bounds::at(container, time);
        }
        Bounds {
            time,
            base: f64::NEG_INFINITY,
            wall_top: f64::NEG_INFINITY,
            radius_sq: 0.0,
            placed: set.at(time),
            boundaries: &set.boundaries,
        }
    }

    /// A particle centre must be finite, above the base, and inside the wall below its rim.
    /// Inlined into the drift, which checks every particle each step; building the error is
    /// apart, since it is rare.
    #[inline(always)]
    pub(super) fn check(&self, id: i64, x: Vector) -> Result<(), EngineError> {
        let inside_wall = x.x * x.x + x.y * x.y <= self.radius_sq || x.z >= self.wall_top;
        let held = self.placed.iter().all(|b| b.holds(x));
        if x.is_finite() && held && x.z >= self.base && inside_wall {
            Ok(())
        } else {
            Err(self.violation(id, x))
        }
    }

    /// What `check` found wrong with centre `x`: the first of its tests in order that fails.
    #[cold]
    #[inline(never)]
    fn violation(&self, id: i64, x: Vector) -> EngineError {
        let time = self.time;
        if !x.is_finite() {
            return EngineError::NonFinite { id, time };
        }
        if let Some(b) = self.placed.iter().find(|b| !b.holds(x)) {
            return match b.role {
                BoundaryRole::Base => EngineError::FellThrough {
                    id,
                    time,
                    z: x.z,
                    base: b.motion.pose.translation.z,
                },
                BoundaryRole::Wall => EngineError::Escaped {
                    id,
                    time,
                    r: x.x.hypot(x.y),
                },
                BoundaryRole::Listed => EngineError::WentThrough {
                    id,
                    time,
                    boundary: self.boundaries[b.index].name.clone(),
                    x: x.to_array(),
                },
            };
        }
        if x.z < self.base {
            return EngineError::FellThrough {
                id,
                time,
                z: x.z,
                base: self.base,
            };
        }
        EngineError::Escaped {
            id,
            time,
            r: x.x.hypot(x.y),
        }
    }
}

/// The deepest contact of a step, relative to the smaller radius.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DeepestContact {
    /// One particle's id.
    pub i: i64,
    /// The other's id, or -1 (wall), -2 (base).
    pub j: i64,
    /// The overlap, d0.
    pub overlap: f64,
    /// overlap / smaller radius.
    pub fraction: f64,
}

impl DeepestContact {
    /// Called for every contact of a step, so it divides only for a new deepest one.
    #[inline]
    pub(super) fn consider(&mut self, i: i64, j: i64, overlap: f64, smaller_radius: f64) {
        if overlap > self.fraction * smaller_radius {
            *self = DeepestContact {
                i,
                j,
                overlap,
                fraction: overlap / smaller_radius,
            };
        }
    }

    /// Takes `later`, the deepest of contacts met after this one's, if it is relatively
    /// deeper (ties keep the earlier, as [`Self::consider`] does).
    #[inline]
    pub(super) fn absorb(&mut self, later: &DeepestContact) {
        if later.fraction > self.fraction {
            *self = *later;
        }
    }

    pub(super) fn check(&self, time: f64, limit: f64) -> Result<(), EngineError> {
        if self.fraction > limit {
            return Err(EngineError::DeepOverlap {
                i: self.i,
                j: self.j,
                overlap: self.overlap,
                fraction: self.fraction,
                limit,
                time,
            });
        }
        Ok(())
    }
}

/// A guard that fired in `warn` mode: what, when, and the numbers behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct GuardEvent {
    /// Time, t0.
    pub time: f64,
    /// `deep_overlap`, `escaped`, `fell_through` or `energy_growth`.
    pub kind: &'static str,
    /// Particle ids (the contact's pair; j = -1 wall, -2 base; 0 where there is none).
    pub i: i64,
    /// See `i`.
    pub j: i64,
    /// The overlap, d0 (or the distance from the axis, or the height, for a particle outside).
    pub value: f64,
    /// The same relative to its limit (overlap / smaller radius; energy now / start).
    pub fraction: f64,
    /// The full message of the guard.
    pub message: String,
}

/// What the scene asks the guards to do: the overlap limit, and stop or warn.
#[derive(Debug, Clone)]
pub(super) struct GuardPolicy {
    pub(super) max_overlap: f64,
    action: GuardAction,
    /// Every event recorded since the start, in order.
    events: Vec<GuardEvent>,
    /// The conditions that held at the last step and the current one, so a condition lasting
    /// many steps is one event (when it starts), not one per step.
    previous: HashSet<(&'static str, i64, i64)>,
    current: HashSet<(&'static str, i64, i64)>,
}

impl GuardPolicy {
    pub(super) fn of_scene(loaded: &LoadedScene) -> GuardPolicy {
        GuardPolicy {
            max_overlap: loaded.scene.run.max_overlap,
            action: loaded.scene.run.on_guard,
            events: Vec::new(),
            previous: HashSet::new(),
            current: HashSet::new(),
        }
    }

    /// Passes `error` on (stop), or records it and lets the run go on (warn). A non-finite
    /// state always stops: there is nothing physical to go on from.
    pub(super) fn handle(&mut self, error: EngineError) -> Result<(), EngineError> {
        let (kind, i, j, value, fraction) = match &error {
            // Nothing physical to go on from; a body's escape is no contact to warn of.
            EngineError::NonFinite { .. }
            | EngineError::BodyBlewUp { .. }
            | EngineError::BodyLeft { .. } => return Err(error),
            _ if self.action == GuardAction::Stop => return Err(error),
            EngineError::Escaped { id, r, .. } => ("escaped", *id, 0, *r, f64::NAN),
            EngineError::FellThrough { id, z, .. } => ("fell_through", *id, 0, *z, f64::NAN),
            // The message names the boundary.
            EngineError::WentThrough { id, .. } => ("went_through", *id, 0, f64::NAN, f64::NAN),
            EngineError::DeepOverlap {
                i,
                j,
                overlap,
                fraction,
                ..
            } => ("deep_overlap", *i, *j, *overlap, *fraction),
            EngineError::EnergyGrowth { start, now, .. } => {
                ("energy_growth", 0, 0, *now, *now / *start)
            }
        };
        let time = match &error {
            EngineError::Escaped { time, .. }
            | EngineError::FellThrough { time, .. }
            | EngineError::WentThrough { time, .. }
            | EngineError::DeepOverlap { time, .. }
            | EngineError::EnergyGrowth { time, .. }
            | EngineError::NonFinite { time, .. }
            | EngineError::BodyBlewUp { time, .. }
            | EngineError::BodyLeft { time, .. } => *time,
        };
        let key = (kind, i, j);
        if self.current.insert(key) && !self.previous.contains(&key) {
            self.events.push(GuardEvent {
                time,
                kind,
                i,
                j,
                value,
                fraction,
                message: error.to_string(),
            });
        }
        Ok(())
    }

    /// Ends a step: what held in it is what the next step's conditions are compared with.
    pub(super) fn end_step(&mut self) {
        if !self.previous.is_empty() || !self.current.is_empty() {
            std::mem::swap(&mut self.previous, &mut self.current);
            self.current.clear();
        }
    }

    pub(super) fn events(&self) -> &[GuardEvent] {
        &self.events
    }
}

/// The guards every engine applies after its step: the deepest overlap, and the energy of an
/// undriven scene.
pub(super) fn check_after_step(engine: &mut dyn Engine) -> Result<(), EngineError> {
    let core = engine.core();
    if let Err(e) = core
        .summary
        .deepest
        .check(core.time, core.guards.max_overlap)
    {
        engine.core_mut().guards.handle(e)?;
    }
    let verdict = match engine.core_mut().energy_watch.take() {
        Some(mut watch) => {
            let (steps, time) = (engine.steps(), engine.time());
            let verdict = watch.check(steps, time, || {
                (
                    engine.mechanical_energy(),
                    engine.particles().kinetic_energy(),
                )
            });
            engine.core_mut().energy_watch = Some(watch);
            verdict
        }
        None => Ok(()),
    };
    if let Err(e) = verdict {
        engine.core_mut().guards.handle(e)?;
        // Warned: measure further growth from here, so one event is one episode of growth.
        if let Some(watch) = engine.core_mut().energy_watch.as_mut() {
            watch.reset();
        }
    }
    engine.core_mut().guards.end_step();
    Ok(())
}

/// Watches the mechanical energy of an undriven scene (no vibration): it can only fall, so
/// growth beyond round-off means the integration is pumping energy in.
#[derive(Debug, Clone)]
pub(super) struct EnergyWatch {
    /// Energy at the first check and the growth tolerated above it then.
    start: Option<(f64, f64)>,
    /// The largest kinetic energy seen at a check, m0 g d0: energy that changed form (a
    /// sphere rolling down a ramp) carries its round-off (rapier's solver's, in `impulse`
    /// mode), so 1% of it is tolerated too; an instability's energy appears from nothing.
    kinetic_max: f64,
    /// Energy with every particle resting on the base, m0 g d0.
    floor: f64,
    particles: usize,
}

impl EnergyWatch {
    /// A watch for scenes with nothing driving them, `None` otherwise.
    pub(super) fn for_scene(loaded: &LoadedScene, mass: &[f64], radius: &[f64]) -> Option<Self> {
        let scene = &loaded.scene;
        let driven = scene.vibration.as_ref().is_some_and(|v| v.amplitude > 0.0)
            || scene
                .boundary
                .iter()
                .any(|b| b.motion.kind != crate::boundary::params::MotionKind::Still)
            || (scene.body.iter())
                .any(|b| b.motion.as_ref().is_some_and(|m| m.kind != crate::boundary::params::MotionKind::Still))
            // Energy leaves with the particles a sink removes.
            || scene.sink.is_some();
        (!driven).then(|| EnergyWatch {
            start: None,
            kinetic_max: 0.0,
            floor: mass
                .iter()
                .zip(radius)
                .map(|(m, a)| m * scene.gravity.g * a)
                .sum(),
            particles: mass.len(),
        })
    }

    /// Called every step; sums the energy (through `energy`: the mechanical and the kinetic)
    /// only every few steps.
    pub(super) fn check(
        &mut self,
        steps: u64,
        time: f64,
        energy: impl FnOnce() -> (f64, f64),
    ) -> Result<(), EngineError> {
        if self.start.is_some() && !steps.is_multiple_of(ENERGY_CHECK_EVERY) {
            return Ok(());
        }
        let (now, kinetic) = energy();
        let (start, tolerance) = *self.start.get_or_insert_with(|| {
            let tolerance = ENERGY_GROWTH_FRACTION * (now - self.floor).max(0.0)
                + ENERGY_GROWTH_PER_PARTICLE * self.particles as f64;
            (now, tolerance)
        });
        self.kinetic_max = self.kinetic_max.max(kinetic);
        if now > start + tolerance + ENERGY_GROWTH_FRACTION * self.kinetic_max {
            return Err(EngineError::EnergyGrowth { start, now, time });
        }
        Ok(())
    }

    /// Forgets the reference energy (after the scene changed, e.g. a held particle released).
    pub(super) fn reset(&mut self) {
        self.start = None;
        self.kinetic_max = 0.0;
    }
}
