//! `[[boundary]]` as a scene writes it (design §10, key names fixed there), and its checked
//! form: every error names the key path (`boundary.<name>.<key>`) and the fix.

use super::{Motion, Shape};

/// A boundary's key out of range or missing: its key path and what is allowed (the scene
/// turns it into its own error of the same text).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scene key `{key}`: {message}")]
pub struct ParamError {
    /// Its key path, `boundary.NAME.KEY`.
    pub key: String,
    /// What is allowed, and the fix.
    pub message: String,
}
use rapier3d_f64::math::Vector;
use serde::{Deserialize, Serialize};

/// The shapes a boundary may have.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    #[default]
    /// `shape = "plane"`.
    Plane,
    /// `shape = "disk"`.
    Disk,
    /// `shape = "cylinder"`.
    Cylinder,
    /// `shape = "box"`.
    Box,
    /// `shape = "cone"`.
    Cone,
    /// `shape = "sphere"`.
    Sphere,
    /// `shape = "mesh"`: an OBJ or STL file.
    Mesh,
}

/// The drives a boundary may have.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionKind {
    #[default]
    /// `kind = "still"` (the default).
    Still,
    /// `kind = "sine"`.
    Sine,
    /// `kind = "rotate"`.
    Rotate,
    /// `kind = "taps"`.
    Taps,
}

/// `[boundary.motion]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionParams {
    /// still | sine | rotate | taps.
    #[serde(default)]
    pub kind: MotionKind,
    /// Unit axis of the motion (normalised on load).
    pub axis: Option<[f64; 3]>,
    /// sine: f, cycles per t0.
    pub frequency: Option<f64>,
    /// sine: A, d0.
    pub amplitude: Option<f64>,
    /// sine, taps: Gamma, the peak acceleration over g.
    pub gamma: Option<f64>,
    /// sine: rad (-pi/2 starts at rest at -A).
    pub phase: Option<f64>,
    /// rotate: a point on the axis, d0.
    pub point: Option<[f64; 3]>,
    /// rotate: rad per t0.
    pub omega: Option<f64>,
    /// rotate: t0 to reach omega from rest.
    pub ramp: Option<f64>,
    /// taps: pulse length, t0.
    pub duration: Option<f64>,
    /// taps: pulse to pulse, t0.
    pub period: Option<f64>,
}

/// One `[[boundary]]`. In code, a constructor gives the shape and `..Default::default()` the
/// rest (the `[wall]` law, still):
///
/// ```
/// use bnp::boundary::BoundaryParams;
/// let floor = BoundaryParams::plane("floor", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
/// let bin = BoundaryParams { mu: Some(0.3), ..BoundaryParams::cuboid("bin", [0.0, 0.0, 10.0], [12.0, 12.0, 20.0]) };
/// assert_eq!((floor.name.as_str(), bin.inside), ("floor", Some(true)));
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryParams {
    /// Used in contact records and key paths (`boundary.<name>.mu`).
    pub name: String,
    /// plane | disk | cylinder | box | cone | sphere | mesh.
    pub shape: ShapeKind,
    /// plane: a point on it, d0.
    pub point: Option<[f64; 3]>,
    /// plane, disk: unit normal (towards the particles for a plane).
    pub normal: Option<[f64; 3]>,
    /// disk, cylinder, box, cone, sphere: the centre, d0.
    pub center: Option<[f64; 3]>,
    /// cylinder, cone: the axis (bottom to top for a cone).
    pub axis: Option<[f64; 3]>,
    /// disk, cylinder, sphere: d0.
    pub radius: Option<f64>,
    /// disk: the radius of a central hole (an orifice), d0 (absent: none).
    pub hole_radius: Option<f64>,
    /// cylinder (absent: infinite), cone: d0.
    pub length: Option<f64>,
    /// box: full edges, d0.
    pub size: Option<[f64; 3]>,
    /// cone: d0.
    pub radius_bottom: Option<f64>,
    /// cone: d0.
    pub radius_top: Option<f64>,
    /// cylinder, box, cone (default true), sphere (default false): the particles are inside.
    pub inside: Option<bool>,
    /// mesh: OBJ or STL file, relative to the scene.
    pub file: Option<String>,
    /// mesh: the factor its vertices are multiplied by (default 1).
    pub scale: Option<f64>,
    /// mesh: added to its scaled vertices, d0 (default none).
    pub offset: Option<[f64; 3]>,
    /// mesh: touched from both sides (default false: from the side its triangles' winding
    /// faces, counter-clockwise seen from the particles).
    pub two_sided: Option<bool>,
    /// Per-boundary law overrides (default `[wall]`): m0 g / d0.
    pub kn: Option<f64>,
    /// m0 g / d0.
    pub kt: Option<f64>,
    /// 1/t0.
    pub gamma_n: Option<f64>,
    /// 1/t0.
    pub gamma_t: Option<f64>,
    /// Coulomb friction coefficient.
    pub mu: Option<f64>,
    /// `[boundary.motion]` (default still).
    #[serde(default)]
    pub motion: MotionParams,
    /// Boundaries of one group move as one body (they must have one motion).
    pub group: Option<String>,
    /// A shutter: there while `bnp prepare` fills and settles the bed (a silo's orifice
    /// closed), gone when the scene runs.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub shutter: bool,
}

/// What a boundary is in contact records, the series' contact counts and the guards' messages:
/// the paper's container's base (records `j` = -2, kind `base`, every contact a base contact,
/// the air moving with it) or wall (`j` = -1, kind `wall`), or one of the scene's
/// `[[boundary]]` list (`j` = -(index + 1), kind its name; the contacts from above of one
/// moving with a vertical sine count as base contacts).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundaryRole {
    /// The paper's base plane.
    Base,
    /// The paper's cylinder wall.
    Wall,
    /// A `[[boundary]]` of the scene.
    Listed,
}

/// A boundary ready for the engines: its shape, its motion, and its name.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    /// Its name (`boundary.<name>.<key>` in errors and key paths).
    pub name: String,
    /// Its geometry, in its own frame.
    pub shape: Shape,
    /// How its frame moves.
    pub motion: Motion,
    /// Whether it is there only while `bnp prepare` settles the bed.
    pub shutter: bool,
    /// The paper's base or wall, or a listed boundary.
    pub role: BoundaryRole,
}

impl BoundaryParams {
    /// A plane through `point` (d0) with the unit `normal` towards the particles.
    pub fn plane(name: &str, point: [f64; 3], normal: [f64; 3]) -> BoundaryParams {
        BoundaryParams {
            name: name.into(),
            shape: ShapeKind::Plane,
            point: Some(point),
            normal: Some(normal),
            ..Default::default()
        }
    }

    /// A closed box of full edges `size` (d0) about `center`, the particles inside.
    pub fn cuboid(name: &str, center: [f64; 3], size: [f64; 3]) -> BoundaryParams {
        BoundaryParams {
            name: name.into(),
            shape: ShapeKind::Box,
            center: Some(center),
            size: Some(size),
            inside: Some(true),
            ..Default::default()
        }
    }

    /// An infinite cylinder of `radius` (d0) about the `axis` through `center`, the particles
    /// inside (set `length` for an open tube).
    pub fn cylinder(name: &str, center: [f64; 3], axis: [f64; 3], radius: f64) -> BoundaryParams {
        BoundaryParams {
            name: name.into(),
            shape: ShapeKind::Cylinder,
            center: Some(center),
            axis: Some(axis),
            radius: Some(radius),
            inside: Some(true),
            ..Default::default()
        }
    }

    /// The checked boundary, with gravity `g` (Gamma's unit); a mesh's candidate grid is built
    /// for spheres of the radii `grid_radii`.
    pub fn checked(&self, g: f64, grid_radii: &[f64]) -> Result<Boundary, ParamError> {
        let key = |k: &str| format!("boundary.{}.{k}", self.name);
        let invalid = |k: &str, message: String| ParamError {
            key: key(k),
            message,
        };
        let needed = |k: &str, v: Option<f64>| {
            v.ok_or_else(|| invalid(k, format!("a {:?} boundary needs `{k}`", self.shape)))
        };
        let positive = |k: &str, v: Option<f64>| {
            let v = needed(k, v)?;
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(invalid(k, format!("must be positive and finite, got {v}")))
            }
        };
        let vector = |k: &str, v: Option<[f64; 3]>| {
            let v = v.ok_or_else(|| {
                invalid(
                    k,
                    format!("a {:?} boundary needs `{k}` = [x, y, z]", self.shape),
                )
            })?;
            let v = Vector::from(v);
            if v.is_finite() {
                Ok(v)
            } else {
                Err(invalid(k, "must be finite".into()))
            }
        };
        let unit = |k: &str, v: Option<[f64; 3]>| {
            let v = vector(k, v)?;
            let length = v.length();
            if length > 0.0 {
                Ok(v / length)
            } else {
                Err(invalid(k, "must not be the zero vector".into()))
            }
        };
        let inside = |default: bool| self.inside.unwrap_or(default);
        let shape = match self.shape {
            ShapeKind::Plane => Shape::Plane {
                point: vector("point", self.point)?,
                normal: unit("normal", self.normal)?,
            },
            ShapeKind::Disk => {
                let radius = positive("radius", self.radius)?;
                let hole = self.hole_radius.unwrap_or(0.0);
                if !(0.0..radius).contains(&hole) {
                    return Err(invalid(
                        "hole_radius",
                        format!(
                            "must be at least 0 and below the disk's radius {radius}, got {hole}"
                        ),
                    ));
                }
                Shape::Disk {
                    center: vector("center", self.center)?,
                    normal: unit("normal", self.normal)?,
                    radius,
                    hole,
                }
            }
            ShapeKind::Cylinder => Shape::Cylinder {
                center: vector("center", self.center)?,
                axis: unit("axis", self.axis)?,
                radius: positive("radius", self.radius)?,
                length: match self.length {
                    None => None,
                    l => Some(positive("length", l)?),
                },
                inside: inside(true),
            },
            ShapeKind::Box => Shape::Box {
                center: vector("center", self.center)?,
                size: {
                    let s = vector("size", self.size)?;
                    if s.min_element() > 0.0 {
                        s
                    } else {
                        return Err(invalid("size", "every edge must be positive".into()));
                    }
                },
                inside: inside(true),
            },
            ShapeKind::Cone => {
                let (bottom, top) = (
                    needed("radius_bottom", self.radius_bottom)?,
                    needed("radius_top", self.radius_top)?,
                );
                if bottom < 0.0 || top < 0.0 || bottom.max(top) == 0.0 {
                    return Err(invalid(
                        "radius_bottom",
                        "the radii must be at least 0 and not both 0".into(),
                    ));
                }
                Shape::Cone {
                    center: vector("center", self.center)?,
                    axis: unit("axis", self.axis)?,
                    radius_bottom: bottom,
                    radius_top: top,
                    length: positive("length", self.length)?,
                    inside: inside(true),
                }
            }
            ShapeKind::Sphere => Shape::Sphere {
                center: vector("center", self.center)?,
                radius: positive("radius", self.radius)?,
                inside: inside(false),
            },
            ShapeKind::Mesh => {
                let file = self.file.as_ref().ok_or_else(|| {
                    invalid("file", "a mesh boundary needs `file` = \"NAME.obj\" or \"NAME.stl\" (relative to the scene)".into())
                })?;
                let scale = match self.scale {
                    None => 1.0,
                    s => positive("scale", s)?,
                };
                let offset = match self.offset {
                    None => Vector::ZERO,
                    o => vector("offset", o)?,
                };
                let mesh = super::mesh::TriangleMesh::read_shared(
                    std::path::Path::new(file),
                    scale,
                    offset,
                    grid_radii,
                )
                .map_err(|e| invalid("file", e))?;
                Shape::Mesh {
                    mesh,
                    offset: Vector::ZERO,
                    two_sided: self.two_sided.unwrap_or(false),
                }
            }
        };
        Ok(Boundary {
            name: self.name.clone(),
            shape,
            motion: (self.motion).checked(&format!("boundary.{}", self.name), g)?,
            shutter: self.shutter,
            role: BoundaryRole::Listed,
        })
    }
}

impl MotionParams {
    /// The checked motion of the table at key path `owner` (`boundary.NAME`, `body.NAME`),
    /// with gravity `g`.
    pub fn checked(&self, owner: &str, g: f64) -> Result<Motion, ParamError> {
        let key = |k: &str| format!("{owner}.motion.{k}");
        let invalid = |k: &str, message: String| ParamError {
            key: key(k),
            message,
        };
        let needed = |k: &str, v: Option<f64>| {
            v.filter(|v| v.is_finite())
                .ok_or_else(|| invalid(k, format!("a {:?} motion needs a finite `{k}`", self.kind)))
        };
        let axis = || {
            let v = Vector::from(self.axis.unwrap_or([0.0, 0.0, 1.0]));
            let length = v.length();
            if length > 0.0 && v.is_finite() {
                Ok(v / length)
            } else {
                Err(invalid("axis", "must be a finite, non-zero vector".into()))
            }
        };
        Ok(match self.kind {
            MotionKind::Still => Motion::Still,
            MotionKind::Sine => {
                let frequency = needed("frequency", self.frequency)?;
                if frequency <= 0.0 {
                    return Err(invalid("frequency", "must be positive".into()));
                }
                let omega = 2.0 * std::f64::consts::PI * frequency;
                let amplitude = match (self.amplitude, self.gamma) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            "gamma",
                            "amplitude and gamma are both given; give one (gamma = amplitude (2 pi f)^2 / g)".into(),
                        ))
                    }
                    (Some(a), None) => a,
                    (None, Some(gamma)) => gamma * g / (omega * omega),
                    (None, None) => {
                        return Err(invalid("amplitude", "a sine motion needs amplitude or gamma".into()))
                    }
                };
                Motion::Sine {
                    axis: axis()?,
                    amplitude,
                    omega,
                    phase: self.phase.unwrap_or(0.0),
                }
            }
            MotionKind::Rotate => Motion::Rotate {
                axis: axis()?,
                point: Vector::from(self.point.unwrap_or([0.0; 3])),
                omega: needed("omega", self.omega)?,
                ramp: self.ramp.unwrap_or(0.0).max(0.0),
            },
            MotionKind::Taps => {
                let (duration, period) = (
                    needed("duration", self.duration)?,
                    needed("period", self.period)?,
                );
                if !(duration > 0.0 && duration <= period) {
                    return Err(invalid(
                        "duration",
                        format!("must be positive and at most the period ({period})"),
                    ));
                }
                Motion::Taps {
                    axis: axis()?,
                    peak_acceleration: needed("gamma", self.gamma)? * g,
                    duration,
                    period,
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boundary(text: &str) -> Result<Boundary, String> {
        let params: BoundaryParams = toml::from_str(text).map_err(|e| e.to_string())?;
        params.checked(1.0, &[0.5]).map_err(|e| e.to_string())
    }

    #[test]
    fn boundaries_read_with_their_shapes_and_motions() {
        let floor = boundary(
            "name = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 2]\n[motion]\nkind = \"sine\"\nfrequency = 0.107\ngamma = 3.39",
        )
        .unwrap();
        assert_eq!(
            floor.shape,
            Shape::Plane {
                point: Vector::ZERO,
                normal: Vector::Z
            }
        );
        let Motion::Sine { amplitude, .. } = floor.motion else {
            panic!("{:?}", floor.motion)
        };
        assert!((amplitude - 7.5).abs() < 1e-3);
        let drum = boundary(
            "name = \"drum\"\nshape = \"cylinder\"\ncenter = [0, 0, 0]\naxis = [1, 0, 0]\nradius = 10\nlength = 4\n[motion]\nkind = \"rotate\"\naxis = [1, 0, 0]\nomega = 0.5\nramp = 2",
        )
        .unwrap();
        assert!(
            matches!(drum.shape, Shape::Cylinder { inside: true, length: Some(l), .. } if l == 4.0)
        );
        assert!(matches!(drum.motion, Motion::Rotate { omega, .. } if omega == 0.5));
    }

    #[test]
    fn bad_boundaries_are_refused_naming_the_key() {
        let cases = [
            ("name = \"w\"\nshape = \"torus\"", "unknown variant `torus`"),
            ("name = \"w\"\nshape = \"plane\"\npoint = [0, 0, 0]", "boundary.w.normal"),
            ("name = \"w\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 0]", "zero vector"),
            ("name = \"w\"\nshape = \"sphere\"\ncenter = [0, 0, 0]\nradius = -1", "boundary.w.radius"),
            ("name = \"w\"\nshape = \"box\"\ncenter = [0, 0, 0]\nsize = [1, 0, 1]", "boundary.w.size"),
            ("name = \"w\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\ncolour = 1", "unknown field `colour`"),
            (
                "name = \"w\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n[motion]\nkind = \"sine\"\nfrequency = 1\namplitude = 1\ngamma = 2",
                "both given",
            ),
            (
                "name = \"w\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n[motion]\nkind = \"taps\"\ngamma = 2\nduration = 3\nperiod = 1",
                "boundary.w.motion.duration",
            ),
            ("name = \"w\"\nshape = \"mesh\"\nfile = \"drum.obj\"", "boundary.w.file"),
        ];
        for (text, expected) in cases {
            let err = boundary(text).unwrap_err();
            assert!(err.contains(expected), "{text}: {err}");
        }
    }
}
