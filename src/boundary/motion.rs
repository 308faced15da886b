//! The drives of design §10: how a boundary's frame moves. A pose maps a point of the
//! boundary's own frame to the world, x = R(t) (x0 - c) + c + d(t), for a rotation R about the
//! axis through c and a translation d; the velocity of the boundary's material at a world point
//! is what a contact's relative velocity needs. Translations along an axis have their -0
//! components made +0 (`+ Vector::ZERO`), so a drive along z is bitwise the scalar one the
//! paper's container has always used.

use rapier3d_f64::math::{Matrix, Vector};

/// A boundary's motion.
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// Never moves.
    Still,
    /// Stays at one pose (a drive stopped where it was).
    Held(Pose),
    /// d(t) = amplitude sin(omega t + phase) along the unit `axis`.
    Sine {
        /// Unit direction of the displacement.
        axis: Vector,
        /// Amplitude, d0.
        amplitude: f64,
        /// 2 pi f, 1/t0.
        omega: f64,
        /// rad.
        phase: f64,
    },
    /// The scene's drive (`[vibration]` and its `changes`) along the unit `axis`: one sine,
    /// then each later drive from the cycle start it takes over at.
    Drive {
        /// Unit direction of the displacement.
        axis: Vector,
        /// The drive's segments in time.
        drive: super::Drive,
    },
    /// Rotation about the unit `axis` through `point` at `omega` (rad/t0), reached linearly
    /// over `ramp` t0 from rest.
    Rotate {
        /// Unit rotation axis.
        axis: Vector,
        /// A point of the axis, d0.
        point: Vector,
        /// Angular speed once ramped, rad/t0.
        omega: f64,
        /// Time to reach it from rest, t0 (0: at once).
        ramp: f64,
    },
    /// Half-sine displacement pulses along the unit `axis`, one every `period` t0, each
    /// `duration` long with peak acceleration `peak_acceleration` (Gamma g): d = h sin(pi tau /
    /// duration) for tau = t mod period < duration, h = peak_acceleration (duration / pi)^2.
    Taps {
        /// Unit direction of the taps.
        axis: Vector,
        /// Peak acceleration of a tap, d0/t0^2 (in units of g when g = 1).
        peak_acceleration: f64,
        /// Length of a tap, t0.
        duration: f64,
        /// Time from one tap's start to the next's, t0.
        period: f64,
    },
}

/// Where a boundary's frame is at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation angle about the motion's axis through its point, rad (0 without rotation).
    pub angle: f64,
    /// That axis (unit; any without rotation).
    pub axis: Vector,
    /// The rotation's matrix, computed with the pose (a contact then needs no trigonometry).
    pub rotation: Matrix,
    /// A point of the rotation axis, d0.
    pub point: Vector,
    /// Translation, d0.
    pub translation: Vector,
}

impl Pose {
    /// The world position of the body-frame point `x0`.
    #[inline]
    pub fn to_world(&self, x0: Vector) -> Vector {
        self.rotation * (x0 - self.point) + self.point + self.translation
    }

    /// The body-frame position of the world point `x`.
    #[inline]
    pub fn to_body(&self, x: Vector) -> Vector {
        self.rotation.transpose() * (x - self.translation - self.point) + self.point
    }

    /// A body-frame direction in the world.
    #[inline]
    pub fn direction_to_world(&self, v: Vector) -> Vector {
        self.rotation * v
    }

    /// A world direction in the body frame.
    pub fn direction_to_body(&self, v: Vector) -> Vector {
        self.rotation.transpose() * v
    }

    /// Whether the frame is rotated (otherwise only translated).
    pub fn rotates(&self) -> bool {
        self.angle != 0.0
    }
}

impl Motion {
    /// Whether this is a vertical sine of no phase: the motion a `[[boundary]]` scene's base
    /// (its series' `base_z`) follows.
    pub fn is_vertical_sine(&self) -> bool {
        matches!(*self, Motion::Sine { axis, phase, .. } if axis == Vector::Z && phase == 0.0)
    }

    /// The pose at time `t`.
    pub fn pose(&self, t: f64) -> Pose {
        let still = Pose {
            angle: 0.0,
            axis: Vector::Z,
            rotation: Matrix::IDENTITY,
            point: Vector::ZERO,
            translation: Vector::ZERO,
        };
        match *self {
            Motion::Still => still,
            Motion::Held(pose) => pose,
            Motion::Sine {
                axis,
                amplitude,
                omega,
                phase,
            } => Pose {
                translation: amplitude * (omega * t + phase).sin() * axis + Vector::ZERO,
                ..still
            },
            Motion::Drive { axis, ref drive } => Pose {
                translation: drive.z(t) * axis + Vector::ZERO,
                ..still
            },
            Motion::Rotate {
                axis,
                point,
                omega,
                ramp,
            } => {
                let angle = if t < ramp {
                    0.5 * omega * t * t / ramp
                } else {
                    omega * (t - 0.5 * ramp)
                };
                Pose {
                    angle,
                    axis,
                    rotation: Matrix::from_axis_angle(axis, angle),
                    point,
                    translation: Vector::ZERO,
                }
            }
            Motion::Taps { axis, .. } => Pose {
                translation: self.tap(t).0 * axis + Vector::ZERO,
                ..still
            },
        }
    }

    /// A tap's displacement and velocity along its axis at `t`.
    fn tap(&self, t: f64) -> (f64, f64) {
        let Motion::Taps {
            peak_acceleration,
            duration,
            period,
            ..
        } = *self
        else {
            return (0.0, 0.0);
        };
        let tau = t.rem_euclid(period);
        if tau >= duration {
            return (0.0, 0.0);
        }
        let k = std::f64::consts::PI / duration;
        let h = peak_acceleration / (k * k);
        ((k * tau).sin() * h, (k * tau).cos() * h * k)
    }

    /// The velocity at time `t` of the boundary's material at the world point `x`, d0/t0.
    pub fn velocity_at(&self, t: f64, x: Vector) -> Vector {
        match *self {
            Motion::Still | Motion::Held(_) => Vector::ZERO,
            Motion::Sine {
                axis,
                amplitude,
                omega,
                phase,
            } => amplitude * omega * (omega * t + phase).cos() * axis + Vector::ZERO,
            Motion::Drive { axis, ref drive } => drive.vz(t) * axis + Vector::ZERO,
            Motion::Rotate { axis, point, .. } => self.rotation_rate(t) * axis.cross(x - point),
            Motion::Taps { axis, .. } => self.tap(t).1 * axis + Vector::ZERO,
        }
    }

    /// A rotation's angular speed at `t`, rad/t0 (0 for the other motions).
    fn rotation_rate(&self, t: f64) -> f64 {
        match *self {
            Motion::Rotate { omega, ramp, .. } if t < ramp => omega * t / ramp,
            Motion::Rotate { omega, .. } => omega,
            _ => 0.0,
        }
    }
}

/// A motion at one time: its pose and the velocity field of the boundary's material, computed
/// once per step (the particles' contacts then need no trigonometry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionAt {
    /// Where the frame is.
    pub pose: Pose,
    /// Velocity of the frame's translation, d0/t0.
    translation_velocity: Vector,
    /// Angular velocity about the axis through `pose.point`, rad/t0 (zero without rotation).
    spin: Vector,
}

impl MotionAt {
    /// The material velocity at the world point `x`, d0/t0.
    #[inline]
    pub fn velocity_at(&self, x: Vector) -> Vector {
        if self.spin == Vector::ZERO {
            self.translation_velocity
        } else {
            self.translation_velocity + self.spin.cross(x - self.pose.point)
        }
    }

    /// The angular velocity of the frame, rad/t0 (zero without rotation).
    pub fn spin(&self) -> Vector {
        self.spin
    }
}

impl Motion {
    /// The pose and velocity field at time `t`.
    pub fn at(&self, t: f64) -> MotionAt {
        let pose = self.pose(t);
        let (translation_velocity, spin) = match *self {
            Motion::Rotate { axis, .. } => (Vector::ZERO, self.rotation_rate(t) * axis),
            _ => (self.velocity_at(t, Vector::ZERO), Vector::ZERO),
        };
        MotionAt {
            pose,
            translation_velocity,
            spin,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motions() -> Vec<Motion> {
        let axis = Vector::new(1.0, 2.0, 2.0) / 3.0;
        vec![
            Motion::Sine {
                axis,
                amplitude: 7.5,
                omega: 0.672,
                phase: -0.5 * std::f64::consts::PI,
            },
            Motion::Rotate {
                axis,
                point: Vector::new(1.0, -2.0, 0.5),
                omega: 0.8,
                ramp: 2.0,
            },
            Motion::Taps {
                axis: Vector::Z,
                peak_acceleration: 3.0,
                duration: 0.5,
                period: 4.0,
            },
        ]
    }

    #[test]
    fn the_velocity_is_the_time_derivative_of_the_pose() {
        let x0 = Vector::new(3.0, 1.0, -2.0);
        for motion in motions() {
            for t in [0.1, 0.3, 1.7, 2.5, 4.2, 9.9] {
                let h = 1e-6;
                let x = motion.pose(t).to_world(x0);
                let numeric =
                    (motion.pose(t + h).to_world(x0) - motion.pose(t - h).to_world(x0)) / (2.0 * h);
                let v = motion.velocity_at(t, x);
                assert!(
                    (v - numeric).length() < 1e-6 * (1.0 + v.length()),
                    "{motion:?} t {t}: {v:?} against {numeric:?}"
                );
            }
        }
    }

    #[test]
    fn a_motion_at_one_time_gives_the_same_pose_and_velocities() {
        for motion in motions() {
            for t in [0.3, 1.7, 4.2] {
                let at = motion.at(t);
                assert_eq!(at.pose, motion.pose(t));
                for x in [Vector::new(3.0, 1.0, -2.0), Vector::new(-1.0, 0.5, 4.0)] {
                    let (a, b) = (at.velocity_at(x), motion.velocity_at(t, x));
                    assert!((a - b).length() < 1e-12 * (1.0 + b.length()), "{motion:?}");
                }
            }
        }
    }

    #[test]
    fn poses_invert_and_the_drives_start_as_stated() {
        let x = Vector::new(-1.0, 4.0, 2.5);
        for motion in motions() {
            let pose = motion.pose(3.3);
            assert!((pose.to_body(pose.to_world(x)) - x).length() < 1e-12);
            let d = Vector::new(0.0, 0.6, 0.8);
            assert!((pose.direction_to_body(pose.direction_to_world(d)) - d).length() < 1e-12);
        }
        // A sine with phase -pi/2 starts at rest at -A (the way other codes' wiggle can be
        // made to start): zero velocity at t = 0.
        let sine = &motions()[0];
        assert!(sine.velocity_at(0.0, Vector::ZERO).length() < 1e-12);
        assert!((sine.pose(0.0).translation.length() - 7.5).abs() < 1e-12);
        // A ramped rotation reaches omega at the end of the ramp and then turns uniformly.
        let rotate = &motions()[1];
        let point = Vector::new(1.0, -2.0, 0.5);
        let arm = Vector::new(1.0, 2.0, 2.0).cross(Vector::X).normalize();
        assert!((rotate.velocity_at(2.0, point + arm).length() - 0.8).abs() < 1e-12);
        assert!((rotate.pose(12.0).angle - rotate.pose(2.0).angle - 8.0).abs() < 1e-12);
        // A tap's peak deceleration is Gamma g at the middle of the pulse, and it ends at rest.
        let tap = &motions()[2];
        let z = |t: f64| tap.pose(t).translation.z;
        let h = 1e-4;
        let acceleration = (z(0.25 + h) - 2.0 * z(0.25) + z(0.25 - h)) / (h * h);
        assert!((acceleration + 3.0).abs() < 1e-5, "{acceleration}");
        assert_eq!((z(0.5), z(3.9)), (0.0, 0.0));
        assert!(z(4.25) > 0.0, "the next period's tap");
    }
}
