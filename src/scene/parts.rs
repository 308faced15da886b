//! The scene hands each part its own parameters: the container, the base's drive, the
//! boundaries and the outflow are built here from the scene's tables, so the parts below the
//! scene never read it.

use super::{DriveChange, Scene};
use crate::boundary::{BoundarySet, Container, Drive, DriveSegment, Motion, Outflow};
use crate::contact::law::LawParams;

impl Scene {
    /// The paper's container of this scene (base plane and cylinder), moving with its drive.
    pub fn container(&self) -> Container {
        Container {
            radius: self.container.diameter / 2.0,
            height: self.container.height,
            drive: self.drive(),
            wall_moves: self.container.wall_moves,
        }
    }

    /// The base's drive: `[vibration]` and its changes; without it, a `[[boundary]]` scene's
    /// first boundary moving with a vertical sine of no phase (a shaken box's: what `base_z`
    /// in the series and the heights above the base then follow), else still.
    pub fn drive(&self) -> Drive {
        let Some(v) = self.vibration.as_ref() else {
            return self.boundary_drive();
        };
        let unit = self.time_unit();
        let first = DriveSegment {
            start: 0.0,
            amplitude: v.amplitude,
            omega: 2.0 * std::f64::consts::PI * v.frequency,
        };
        let changes = v.changes.iter().map(|c| c.segment(unit));
        Drive::of_segments(std::iter::once(first).chain(changes).collect())
    }

    fn boundary_drive(&self) -> Drive {
        let boundaries = self.boundaries().unwrap_or_default();
        boundaries
            .iter()
            .find_map(|b| match b.motion {
                Motion::Sine {
                    amplitude, omega, ..
                } if b.motion.is_vertical_sine() => Some(Drive::sine(amplitude, omega)),
                _ => None,
            })
            .unwrap_or_else(Drive::still)
    }

    /// The scene's boundaries: its `[[boundary]]` list, or the paper's `container` (which
    /// moves with the drive it holds) without one.
    pub fn boundary_set(&self, container: &Container) -> BoundarySet {
        if self.boundary.is_empty() {
            return BoundarySet::of_container(container);
        }
        BoundarySet::new(
            self.boundaries()
                .expect("the boundaries were checked when the scene was loaded"),
        )
    }

    /// The law of each boundary of [`Scene::boundary_set`], in its order: `[wall]` for the
    /// paper's base and wall, each `[[boundary]]`'s overrides of it.
    pub fn boundary_laws(&self) -> Vec<LawParams> {
        if self.boundary.is_empty() {
            return vec![self.wall_law(); 2];
        }
        self.boundary.iter().map(|b| self.boundary_law(b)).collect()
    }

    /// The scene's `[sink]` as an outflow (None without one).
    pub fn outflow(&self) -> Option<Outflow> {
        self.sink.as_ref().map(Outflow::of_params)
    }
}

impl DriveChange {
    /// The drive segment this change stands for (`unit`: the scene's time unit, t0); the one
    /// formula for a scene's changes and a live view's, so a rerun of the run's scene moves
    /// the base bit for bit as the live run did.
    pub fn segment(&self, unit: f64) -> DriveSegment {
        DriveSegment {
            start: self.at_cycle * unit,
            amplitude: self.amplitude,
            omega: 2.0 * std::f64::consts::PI * self.frequency,
        }
    }
}
