//! Runtime guards shared by both modes: a run that turns unphysical stops with the cause and
//! a fix instead of writing garbage. Checked every step: finite positions, particles inside
//! the container, overlaps below [`OVERLAP_LIMIT`]; and, when nothing drives the bed, that
//! the mechanical energy does not grow.

use super::Engine;
use crate::scene::LoadedScene;
use crate::world::Container;
use rapier3d_f64::math::Vector;

/// Largest overlap allowed, as a fraction of the smaller radius of the pair. A healthy
/// Table I bed peaks near 0.2 (0.1 d0 on a small sphere); beyond one half the contact law is
/// outside the small-overlap regime it models and the particle is about to pass through.
pub const OVERLAP_LIMIT: f64 = 0.5;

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
    #[error("particle {id} has a non-finite position at t = {time:.6}: the integration blew up; lower run.dt or check kn and gamma_n")]
    NonFinite { id: i64, time: f64 },
    #[error("particle {id} left the container through the wall at t = {time:.6} (r = {r:.4}); lower run.dt or raise wall.kn")]
    Escaped { id: i64, time: f64, r: f64 },
    #[error("particle {id} fell through the base at t = {time:.6} (z = {z:.4}, base at {base:.4}); lower run.dt or raise wall.kn")]
    FellThrough {
        id: i64,
        time: f64,
        z: f64,
        base: f64,
    },
    #[error("contact {i}-{j} overlaps by {overlap:.4} d0 at t = {time:.6}, {:.0}% of the smaller radius (limit {:.0}%): the contact is too soft for this impact; raise contact.kn or wall.kn, or lower run.dt", 100.0 * fraction, 100.0 * OVERLAP_LIMIT)]
    DeepOverlap {
        i: i64,
        j: i64,
        overlap: f64,
        fraction: f64,
        time: f64,
    },
    #[error("mechanical energy grew from {start:.6e} to {now:.6e} m0 g d0 by t = {time:.6} with nothing driving the bed: the integration is unstable; lower run.dt")]
    EnergyGrowth { start: f64, now: f64, time: f64 },
}

/// The container's extent at one instant, for the per-particle position guard.
pub(super) struct Bounds {
    time: f64,
    base: f64,
    wall_top: f64,
    radius_sq: f64,
}

impl Bounds {
    pub(super) fn at(container: &Container, time: f64) -> Bounds {
        Bounds {
            time,
            base: container.base_z(time),
            wall_top: container.wall_bottom(time) + container.height,
            radius_sq: container.radius * container.radius,
        }
    }

    /// A particle centre must be finite, above the base, and inside the wall below its rim.
    #[inline]
    pub(super) fn check(&self, id: i64, x: Vector) -> Result<(), EngineError> {
        let time = self.time;
        if !x.is_finite() {
            return Err(EngineError::NonFinite { id, time });
        }
        if x.z < self.base {
            return Err(EngineError::FellThrough {
                id,
                time,
                z: x.z,
                base: self.base,
            });
        }
        if x.x * x.x + x.y * x.y > self.radius_sq && x.z < self.wall_top {
            return Err(EngineError::Escaped {
                id,
                time,
                r: x.x.hypot(x.y),
            });
        }
        Ok(())
    }
}

/// The deepest contact of a step, relative to the smaller radius.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DeepestContact {
    pub i: i64,
    pub j: i64,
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

    pub(super) fn check(&self, time: f64) -> Result<(), EngineError> {
        if self.fraction > OVERLAP_LIMIT {
            return Err(EngineError::DeepOverlap {
                i: self.i,
                j: self.j,
                overlap: self.overlap,
                fraction: self.fraction,
                time,
            });
        }
        Ok(())
    }
}

/// The guards every engine applies after its step: the deepest overlap, and the energy of an
/// undriven scene.
pub(super) fn check_after_step(engine: &mut dyn Engine) -> Result<(), EngineError> {
    let core = engine.core();
    core.summary.deepest.check(core.time)?;
    let Some(mut watch) = engine.core_mut().energy_watch.take() else {
        return Ok(());
    };
    let (steps, time) = (engine.steps(), engine.time());
    let verdict = watch.check(steps, time, || engine.mechanical_energy());
    engine.core_mut().energy_watch = Some(watch);
    verdict
}

/// Watches the mechanical energy of an undriven scene (no vibration): it can only fall, so
/// growth beyond round-off means the integration is pumping energy in.
#[derive(Debug, Clone)]
pub(super) struct EnergyWatch {
    /// Energy at the first check and the growth tolerated above it.
    start: Option<(f64, f64)>,
    /// Energy with every particle resting on the base, m0 g d0.
    floor: f64,
    particles: usize,
}

impl EnergyWatch {
    /// A watch for scenes with nothing driving them, `None` otherwise.
    pub(super) fn for_scene(loaded: &LoadedScene, mass: &[f64], radius: &[f64]) -> Option<Self> {
        let scene = &loaded.scene;
        let driven = scene.vibration.as_ref().is_some_and(|v| v.amplitude > 0.0);
        (!driven).then(|| EnergyWatch {
            start: None,
            floor: mass
                .iter()
                .zip(radius)
                .map(|(m, a)| m * scene.gravity.g * a)
                .sum(),
            particles: mass.len(),
        })
    }

    /// Called every step; sums the energy (through `energy`) only every few steps.
    pub(super) fn check(
        &mut self,
        steps: u64,
        time: f64,
        energy: impl FnOnce() -> f64,
    ) -> Result<(), EngineError> {
        if self.start.is_some() && !steps.is_multiple_of(ENERGY_CHECK_EVERY) {
            return Ok(());
        }
        let now = energy();
        let (start, tolerance) = *self.start.get_or_insert_with(|| {
            let tolerance = ENERGY_GROWTH_FRACTION * (now - self.floor).max(0.0)
                + ENERGY_GROWTH_PER_PARTICLE * self.particles as f64;
            (now, tolerance)
        });
        if now > start + tolerance {
            return Err(EngineError::EnergyGrowth { start, now, time });
        }
        Ok(())
    }

    /// Forgets the reference energy (after the scene changed, e.g. a held particle released).
    pub(super) fn reset(&mut self) {
        self.start = None;
    }
}
