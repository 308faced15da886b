//! Outflow (design §10, `[sink]`): a silo's grains leave the scene through its orifice. A
//! particle whose centre falls below the sink's height, or leaves its box, is removed; the
//! engine records each removal and goes on with the particles left.

use rapier3d_f64::math::Vector;
use serde::{Deserialize, Serialize};

/// `[sink]`: a particle whose centre falls below `z`, or leaves the box `min`..`max`, is
/// removed from the scene (d0).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinkParams {
    /// Height below which a centre leaves, d0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z: Option<f64>,
    /// The lower corner of the box a centre must stay in, d0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<[f64; 3]>,
    /// Its upper corner, d0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<[f64; 3]>,
}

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
    /// The outflow of a `[sink]` (its keys checked with the scene).
    pub fn of_params(sink: &SinkParams) -> Outflow {
        Outflow {
            below: sink.z.unwrap_or(f64::NEG_INFINITY),
            min: sink.min.map_or(Vector::NEG_INFINITY, Vector::from),
            max: sink.max.map_or(Vector::INFINITY, Vector::from),
        }
    }

    /// Whether a particle centred at `x` leaves the scene.
    #[inline]
    pub fn takes(&self, x: Vector) -> bool {
        x.z < self.below || x.cmplt(self.min).any() || x.cmpgt(self.max).any()
    }
}
