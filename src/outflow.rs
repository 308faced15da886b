//! Outflow (design §10, `[sink]`): a silo's grains leave the scene through its orifice. A
//! particle whose centre falls below the sink's height, or leaves its box, is removed; the
//! engine records each removal and goes on with the particles left.

use crate::scene::Scene;
use rapier3d_f64::math::Vector;

/// Where particles leave the scene, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outflow {
    /// A centre below this height leaves, d0 (-infinity: no height).
    below: f64,
    /// A centre outside this box leaves, d0 (infinite without a box).
    min: Vector,
    max: Vector,
}

/// One particle that left the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Removal {
    /// When, t0.
    pub time: f64,
    /// Its id in the packing.
    pub id: i64,
    /// Its mass, m0 (a discharge's mass flow is the rate of these).
    pub mass: f64,
}

impl Outflow {
    /// The scene's `[sink]` (None without one; its keys were checked with the scene).
    pub fn of_scene(scene: &Scene) -> Option<Outflow> {
        let sink = scene.sink.as_ref()?;
        Some(Outflow {
            below: sink.z.unwrap_or(f64::NEG_INFINITY),
            min: sink.min.map_or(Vector::NEG_INFINITY, Vector::from),
            max: sink.max.map_or(Vector::INFINITY, Vector::from),
        })
    }

    /// Whether a particle centred at `x` leaves the scene.
    #[inline]
    pub fn takes(&self, x: Vector) -> bool {
        x.z < self.below || x.cmplt(self.min).any() || x.cmpgt(self.max).any()
    }
}
