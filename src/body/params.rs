//! `[[body]]` as a scene writes it (design §15), and its checked form: every error names the
//! key path (`body.<name>.<key>`) and the fix.

use super::rigid::{multiply, Inertia, Quaternion, RigidState};
use super::{Body, LawOverrides};
use crate::boundary::{Motion, ParamError};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{SharedShape, TriMeshFlags};
use rapier3d_f64::math::Vector;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shapes a body may have.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BodyShapeKind {
    #[default]
    /// `shape = "ball"`: `radius`.
    Ball,
    /// `shape = "cuboid"`: `size`, the full edges along the body's x, y, z.
    Cuboid,
    /// `shape = "cylinder"`: `radius`, `length` along the body's z.
    Cylinder,
    /// `shape = "capsule"`: `radius`, `length` of its segment along the body's z.
    Capsule,
    /// `shape = "cone"`: `radius` of its base, `length` along the body's z (apex up).
    Cone,
    /// `shape = "convex"`: the convex hull of `points` or of a `file`'s vertices.
    Convex,
    /// `shape = "mesh"`: a closed triangle surface from a `file`.
    Mesh,
}

/// One `[[body]]`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyParams {
    /// A word: key paths `body.<name>.*`, contact records, series columns.
    pub name: String,
    /// ball | cuboid | cylinder | capsule | cone | convex | mesh.
    pub shape: BodyShapeKind,
    /// cuboid: full edges along the body's x, y, z, d0.
    pub size: Option<[f64; 3]>,
    /// ball, cylinder, capsule, cone: d0.
    pub radius: Option<f64>,
    /// cylinder, cone: along the body's z; capsule: its segment, d0.
    pub length: Option<f64>,
    /// convex: the points whose hull it is, body frame, d0.
    pub points: Option<Vec<[f64; 3]>>,
    /// convex, mesh: an OBJ or STL file, relative to the scene.
    pub file: Option<String>,
    /// convex, mesh: the factor the file's vertices are multiplied by (default 1).
    pub scale: Option<f64>,
    /// m0 / d0^3 (or `mass`).
    pub density: Option<f64>,
    /// m0 (or `density`).
    pub mass: Option<f64>,
    /// The centre of mass at t = 0, lab frame, d0.
    pub position: [f64; 3],
    /// Unit quaternion [w, x, y, z], body to lab (default: none; normalised with a warning).
    pub orientation: Option<[f64; 4]>,
    /// [ax, ay, az, angle in rad], body to lab (instead of `orientation`).
    pub axis_angle: Option<[f64; 4]>,
    /// d0/t0.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// 1/t0, lab frame.
    #[serde(default)]
    pub omega: [f64; 3],
    /// Held where it is: it feels forces but does not move.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fixed: bool,
    /// Driven instead: moved as a boundary's `[boundary.motion]` moves it (still, sine,
    /// rotate, taps), the pose above being the motion's frame at rest.
    pub motion: Option<crate::boundary::MotionParams>,
    /// Law overrides for its contacts (default: `[contact]` with spheres and bodies, the
    /// boundary's law with boundaries): m0 g / d0.
    pub kn: Option<f64>,
    /// m0 g / d0.
    pub kt: Option<f64>,
    /// 1/t0.
    pub gamma_n: Option<f64>,
    /// 1/t0.
    pub gamma_t: Option<f64>,
    /// Coulomb friction coefficient.
    pub mu: Option<f64>,
}

impl BodyParams {
    /// A cuboid of full edges `size` (d0) and `density` centred at `position`, axis-aligned.
    pub fn cuboid(name: &str, size: [f64; 3], density: f64, position: [f64; 3]) -> BodyParams {
        BodyParams {
            name: name.into(),
            shape: BodyShapeKind::Cuboid,
            size: Some(size),
            density: Some(density),
            position,
            ..Default::default()
        }
    }

    /// The checked body, and a warning when its orientation had to be normalised. Relative
    /// files are read from `dir`; a motion's `gamma` is in units of gravity `g`.
    pub fn checked(&self, dir: &Path, g: f64) -> Result<(Body, Option<String>), ParamError> {
        let key = |k: &str| format!("body.{}.{k}", self.name);
        let invalid = |k: &str, message: String| ParamError {
            key: key(k),
            message,
        };
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_alphanumeric() || c == '_') {
            return Err(invalid(
                "name",
                format!(
                    "`{}` must be a word of letters, digits and _ (it names series columns)",
                    self.name
                ),
            ));
        }
        let positive = |k: &str, v: Option<f64>| {
            let v = v.ok_or_else(|| invalid(k, format!("a {:?} body needs `{k}`", self.shape)))?;
            if v > 0.0 && v.is_finite() {
                Ok(v)
            } else {
                Err(invalid(k, format!("must be positive and finite, got {v}")))
            }
        };
        let finite = |k: &str, v: [f64; 3]| {
            let v = Vector::from(v);
            if v.is_finite() {
                Ok(v)
            } else {
                Err(invalid(k, "must be finite".into()))
            }
        };
        let scale = match self.scale {
            None => 1.0,
            s => positive("scale", s)?,
        };
        let file_vertices = || -> Result<(Vec<Vector>, Vec<[u32; 3]>), ParamError> {
            let file = self.file.as_ref().ok_or_else(|| {
                invalid(
                    "file",
                    format!("a {:?} body needs `file` (OBJ or STL)", self.shape),
                )
            })?;
            let (vertices, triangles) = crate::boundary::mesh::read_triangles(&dir.join(file))
                .map_err(|m| invalid("file", m))?;
            Ok((vertices.into_iter().map(|v| scale * v).collect(), triangles))
        };
        // The shape in its own (parry's) frame, and that frame's rotation into the body's:
        // parry's cylinder and cone stand along y, the body's along z.
        let y_to_z: Quaternion = {
            let h = std::f64::consts::FRAC_PI_4;
            [h.cos(), h.sin(), 0.0, 0.0]
        };
        let identity: Quaternion = [1.0, 0.0, 0.0, 0.0];
        let (shape, shape_in_user) = match self.shape {
            BodyShapeKind::Ball => (
                SharedShape::ball(positive("radius", self.radius)?),
                identity,
            ),
            BodyShapeKind::Cuboid => {
                let size = self
                    .size
                    .ok_or_else(|| invalid("size", "a cuboid needs `size` = [x, y, z]".into()))?;
                for (axis, v) in ["x", "y", "z"].iter().zip(size) {
                    if !(v > 0.0 && v.is_finite()) {
                        return Err(invalid(
                            "size",
                            format!("its {axis} edge must be positive and finite, got {v}"),
                        ));
                    }
                }
                let half = 0.5 * Vector::from(size);
                (SharedShape::cuboid(half.x, half.y, half.z), identity)
            }
            BodyShapeKind::Cylinder => {
                let (r, l) = (
                    positive("radius", self.radius)?,
                    positive("length", self.length)?,
                );
                (SharedShape::cylinder(0.5 * l, r), y_to_z)
            }
            BodyShapeKind::Cone => {
                let (r, l) = (
                    positive("radius", self.radius)?,
                    positive("length", self.length)?,
                );
                (SharedShape::cone(0.5 * l, r), y_to_z)
            }
            BodyShapeKind::Capsule => {
                let (r, l) = (
                    positive("radius", self.radius)?,
                    positive("length", self.length)?,
                );
                (SharedShape::capsule_z(0.5 * l, r), identity)
            }
            BodyShapeKind::Convex => {
                let points: Vec<Vector> = match (&self.points, &self.file) {
                    (Some(_), Some(_)) => {
                        return Err(invalid(
                            "points",
                            "give `points` or `file`, not both".into(),
                        ))
                    }
                    (Some(points), None) => {
                        let points: Vec<Vector> =
                            points.iter().map(|&p| scale * Vector::from(p)).collect();
                        if points.iter().any(|p| !p.is_finite()) {
                            return Err(invalid("points", "must be finite".into()));
                        }
                        points
                    }
                    (None, _) => file_vertices()?.0,
                };
                let hull = SharedShape::convex_hull(&points).ok_or_else(|| {
                    invalid(
                        if self.file.is_some() {
                            "file"
                        } else {
                            "points"
                        },
                        format!(
                            "the {} points span no volume (at least 4 not in a plane are needed)",
                            points.len()
                        ),
                    )
                })?;
                (hull, identity)
            }
            BodyShapeKind::Mesh => {
                let (vertices, triangles) = file_vertices()?;
                let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
                let mesh = SharedShape::trimesh_with_flags(vertices, triangles, flags)
                    .map_err(|e| invalid("file", format!("not a valid triangle mesh: {e}")))?;
                (mesh, identity)
            }
        };
        let properties = shape.mass_properties(1.0);
        let volume = properties.mass();
        if !(volume > 1e-12 && volume.is_finite()) {
            let (k, fix) = match self.shape {
                BodyShapeKind::Convex if self.points.is_some() => {
                    ("points", "at least 4 points not in one plane are needed")
                }
                BodyShapeKind::Convex => ("file", "its vertices must not lie in one plane"),
                _ => (
                    "file",
                    "a mesh body must be a closed surface wound outwards",
                ),
            };
            return Err(invalid(
                k,
                format!("the shape encloses no volume ({volume}); {fix}"),
            ));
        }
        let mass = match (self.density, self.mass) {
            (Some(_), Some(_)) => {
                return Err(invalid("mass", "give `density` or `mass`, not both".into()))
            }
            (Some(rho), None) => positive("density", Some(rho))? * volume,
            (None, Some(m)) => positive("mass", Some(m))?,
            (None, None) => {
                return Err(invalid(
                    "density",
                    "a body needs `density` (m0/d0^3) or `mass` (m0)".into(),
                ))
            }
        };
        let principal = properties.principal_inertia() * (mass / volume);
        let frame = properties.principal_inertia_local_frame;
        let principal_in_shape: Quaternion = [frame.w, frame.x, frame.y, frame.z];
        let (user, warning) = self.orientation_checked(&invalid)?;
        let principal_in_user = multiply(&shape_in_user, &principal_in_shape);
        let orientation = multiply(&user, &principal_in_user);
        let inertia = Inertia { mass, principal };
        let omega = finite("omega", self.omega)?;
        let initial = RigidState {
            position: finite("position", self.position)?,
            velocity: finite("velocity", self.velocity)?,
            orientation,
            angular_momentum: inertia.angular_momentum(&orientation, omega),
        };
        let law = LawOverrides {
            kn: self.kn,
            kt: self.kt,
            gamma_n: self.gamma_n,
            gamma_t: self.gamma_t,
            mu: self.mu,
        };
        for (k, v) in [
            ("kn", self.kn),
            ("kt", self.kt),
            ("gamma_n", self.gamma_n),
            ("gamma_t", self.gamma_t),
            ("mu", self.mu),
        ] {
            if v.is_some_and(|v| !(v >= 0.0 && v.is_finite())) {
                return Err(invalid(
                    k,
                    format!("must be non-negative and finite, got {v:?}"),
                ));
            }
        }
        let drive = match (&self.motion, self.fixed) {
            (Some(_), true) => {
                return Err(invalid(
                    "motion",
                    "a body is `fixed` or has a `motion`, not both (remove `fixed`)".into(),
                ))
            }
            (Some(motion), false) => Some(motion.checked(&format!("body.{}", self.name), g)?),
            (None, true) => Some(Motion::Still),
            (None, false) => None,
        };
        let com = properties.local_com;
        let reach = shape.compute_local_bounding_sphere().center.distance(com)
            + shape.compute_local_bounding_sphere().radius;
        let body = Body {
            name: self.name.clone(),
            shape,
            inertia,
            principal_in_shape,
            principal_in_user,
            com_in_shape: com,
            diameter: (6.0 * volume / std::f64::consts::PI).cbrt(),
            reach,
            law,
            drive,
            initial,
        };
        Ok((body, warning))
    }

    /// The body-to-lab rotation of `orientation` or `axis_angle` (identity without either),
    /// and a warning when the quaternion was not a unit one.
    fn orientation_checked(
        &self,
        invalid: &dyn Fn(&str, String) -> ParamError,
    ) -> Result<(Quaternion, Option<String>), ParamError> {
        match (self.orientation, self.axis_angle) {
            (Some(_), Some(_)) => Err(invalid(
                "axis_angle",
                "give `orientation` or `axis_angle`, not both".into(),
            )),
            (None, None) => Ok(([1.0, 0.0, 0.0, 0.0], None)),
            (Some(q), None) => {
                let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                if !(norm > 0.0 && norm.is_finite()) {
                    return Err(invalid(
                        "orientation",
                        "must be a finite, non-zero quaternion [w, x, y, z]".into(),
                    ));
                }
                let warning = ((norm - 1.0).abs() > 1e-9).then(|| {
                    format!(
                        "warning: body.{}.orientation has norm {norm}; normalised to a unit quaternion",
                        self.name
                    )
                });
                Ok((q.map(|x| x / norm), warning))
            }
            (None, Some([ax, ay, az, angle])) => {
                let axis = Vector::new(ax, ay, az);
                let length = axis.length();
                if !(length > 0.0 && length.is_finite() && angle.is_finite()) {
                    return Err(invalid(
                        "axis_angle",
                        "must be a finite, non-zero axis and a finite angle [ax, ay, az, rad]"
                            .into(),
                    ));
                }
                let (s, c) = (0.5 * angle).sin_cos();
                let u = s * axis / length;
                Ok(([c, u.x, u.y, u.z], None))
            }
        }
    }
}

/// parry's pose of a unit quaternion and a translation.
pub(super) fn pose(q: &Quaternion, translation: Vector) -> Pose {
    Pose::from_parts(
        translation,
        parry3d_f64::math::Rotation::from_xyzw(q[1], q[2], q[3], q[0]),
    )
}
