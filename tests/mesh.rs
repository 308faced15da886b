//! Triangle-mesh boundaries (`shape = "mesh"`, design §10): a plane made of many triangles is
//! the analytic plane to 1e-9 for a rolling and a sliding sphere (the shear history survives
//! each crossing from one triangle to the next), a meshed box gives the analytic box's contact
//! for random spheres, OBJ and STL read alike, and bad meshes are refused naming the file.

mod common;
use bnp::engine::{DemEngine, Engine};
use bnp::scene::{LoadedScene, Scene};
use rapier3d_f64::math::Vector;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Table I's small sphere.
const MASS: f64 = 1.91 * std::f64::consts::PI / 6.0;

/// An OBJ of the square [-half, half]^2 in the plane through the origin with unit normal
/// `normal`, `cells` x `cells` squares of two triangles each, wound towards `normal`.
fn plane_obj(dir: &Path, normal: Vector, half: f64, cells: usize) -> PathBuf {
    let (u, v) = normal.any_orthonormal_pair();
    // (u, v, normal) right-handed, so u x v = normal: counter-clockwise seen from the front.
    let v = if u.cross(v).dot(normal) > 0.0 { v } else { -v };
    let mut text = String::new();
    let step = 2.0 * half / cells as f64;
    for i in 0..=cells {
        for j in 0..=cells {
            let p = (-half + step * i as f64) * u + (-half + step * j as f64) * v;
            let _ = writeln!(text, "v {:.17e} {:.17e} {:.17e}", p.x, p.y, p.z);
        }
    }
    let id = |i: usize, j: usize| i * (cells + 1) + j + 1;
    for i in 0..cells {
        for j in 0..cells {
            let _ = writeln!(text, "f {} {} {}", id(i, j), id(i + 1, j), id(i + 1, j + 1));
            let _ = writeln!(text, "f {} {} {}", id(i, j), id(i + 1, j + 1), id(i, j + 1));
        }
    }
    let path = dir.join("plane.obj");
    std::fs::write(&path, text).unwrap();
    path
}

/// A still scene of one small sphere and the boundary `boundary` (TOML).
fn scene_with(boundary: &str) -> Scene {
    let text = format!(
        "[run]\nduration = 20\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n[[boundary]]\nname = \"ramp\"\n{boundary}"
    );
    Scene::from_toml_str(&text, Path::new("mesh.toml")).expect("scene parses")
}

/// The sphere at rest on the incline of normal `normal`, pressed in by its weight.
fn on_incline(scene: Scene, normal: Vector) -> DemEngine {
    let overlap = MASS * normal.z / scene.wall.kn;
    let sphere = common::particle(1, "small", 0.5, (0.5 - overlap) * normal, Vector::ZERO);
    DemEngine::new(&LoadedScene::from_parts(scene, vec![sphere]).unwrap())
}

#[test]
fn a_sphere_on_a_meshed_incline_moves_as_on_the_analytic_plane() {
    let dir = tempfile::tempdir().unwrap();
    // Rolling (20 degrees, tan < 7/2 mu) and sliding (70 degrees), each over many triangles.
    for (theta, seconds) in [(20f64.to_radians(), 8.0), (70f64.to_radians(), 4.0)] {
        let normal = Vector::new(theta.sin(), 0.0, theta.cos());
        let obj = plane_obj(dir.path(), normal, 8.0, 64);
        let n = normal.to_array();
        let plane = scene_with(&format!(
            "shape = \"plane\"\npoint = [0, 0, 0]\nnormal = [{}, {}, {}]\n",
            n[0], n[1], n[2]
        ));
        let mesh = scene_with(&format!("shape = \"mesh\"\nfile = \"{}\"\n", obj.display()));
        let (mut analytic, mut meshed) = (on_incline(plane, normal), on_incline(mesh, normal));
        let mut worst: f64 = 0.0;
        while analytic.time() < seconds {
            analytic.step().unwrap();
            meshed.step().unwrap();
            let (a, m) = (analytic.particles(), meshed.particles());
            worst = worst
                .max((a.position[0] - m.position[0]).length())
                .max((a.velocity[0] - m.velocity[0]).length())
                .max((a.spin[0] - m.spin[0]).length());
        }
        let travelled = analytic.particles().position[0].length();
        println!(
            "theta {:.0} deg: travelled {travelled:.2} d0 over triangles of 0.25 d0, largest difference {worst:e}",
            theta.to_degrees()
        );
        assert!(travelled > 2.0, "the sphere crossed many triangles");
        // Measured 9.7e-13 rolling, 7.3e-12 sliding.
        assert!(worst < 1e-10, "theta {theta}: {worst}");
    }
}

/// An OBJ of the axis-aligned box `center` +- `half`, each face two triangles wound outwards.
fn box_obj(dir: &Path, center: Vector, half: Vector) -> PathBuf {
    let mut text = String::new();
    for k in 0..8 {
        let sign = |bit: usize| if k & bit != 0 { 1.0 } else { -1.0 };
        let p = center + Vector::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z);
        let _ = writeln!(text, "v {:.17e} {:.17e} {:.17e}", p.x, p.y, p.z);
    }
    // Corner k has bit 1 for +x, 2 for +y, 4 for +z (1-based in the file).
    let faces = [
        [1, 5, 7, 3], // -x
        [2, 4, 8, 6], // +x
        [1, 2, 6, 5], // -y
        [3, 7, 8, 4], // +y
        [1, 3, 4, 2], // -z
        [5, 6, 8, 7], // +z
    ];
    for [a, b, c, d] in faces {
        let _ = writeln!(text, "f {a} {b} {c}\nf {a} {c} {d}");
    }
    let path = dir.join("box.obj");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_meshed_box_touches_random_spheres_as_the_analytic_box() {
    use rand::{Rng, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let (center, half) = (Vector::new(0.3, -0.2, 1.0), Vector::new(1.0, 1.5, 0.7));
    let obj = box_obj(dir.path(), center, half);
    let mesh_scene = scene_with(&format!("shape = \"mesh\"\nfile = \"{}\"\n", obj.display()));
    let mesh = &mesh_scene.boundaries().unwrap()[0].shape;
    let analytic = bnp::boundary::Shape::Box {
        center,
        size: 2.0 * half,
        inside: false,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (mut faces, mut edges_or_corners) = (0, 0);
    for _ in 0..20_000 {
        let x = center
            + Vector::new(
                rng.random_range(-1.6..1.6),
                rng.random_range(-2.1..2.1),
                rng.random_range(-1.3..1.3),
            );
        let a = 0.5;
        let outside = (x - center).abs().cmpgt(half).any();
        if !outside {
            continue;
        }
        let (mut m, mut e) = (Vec::new(), Vec::new());
        mesh.touches(x, a, &mut m);
        analytic.touches(x, a, &mut e);
        assert_eq!(m.len(), e.len(), "at {x:?}: mesh {m:?}, box {e:?}");
        for (m, e) in m.iter().zip(&e) {
            assert!(
                (m.overlap - e.overlap).abs() < 1e-12,
                "at {x:?}: {m:?} {e:?}"
            );
            assert!(
                (m.normal - e.normal).length() < 1e-9,
                "at {x:?}: {m:?} {e:?}"
            );
            let beyond = (x - center).abs().cmpgt(half);
            if beyond.x as u8 + beyond.y as u8 + beyond.z as u8 == 1 {
                faces += 1;
            } else {
                edges_or_corners += 1;
            }
        }
    }
    println!("{faces} face contacts, {edges_or_corners} edge or corner contacts, all equal");
    assert!(faces > 1000 && edges_or_corners > 200);
}

#[test]
fn a_sphere_s_kept_triangle_list_gives_bitwise_the_grid_s_contacts() {
    // Spheres of two sizes wander about the meshed box (steps of up to 0.03 d0, so each list
    // is kept for a few steps and then made again); each step the contacts through the kept
    // list are those through the grid, bit for bit.
    use rand::{Rng, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let (center, half) = (Vector::new(0.3, -0.2, 1.0), Vector::new(1.0, 1.5, 0.7));
    let obj = box_obj(dir.path(), center, half);
    let mesh = bnp::boundary::mesh::TriangleMesh::read(&obj, 1.0, Vector::ZERO, &[0.5, 1.5])
        .expect("the box mesh");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut touching_steps = 0;
    for a in [0.5, 1.5] {
        let mut near = bnp::boundary::mesh::NearTriangles::default();
        let mut x = center + Vector::new(half.x + 0.3, 0.0, 0.0);
        for _ in 0..20_000 {
            let step = Vector::new(
                rng.random_range(-0.03..0.03),
                rng.random_range(-0.03..0.03),
                rng.random_range(-0.03..0.03),
            );
            // Kept outside the box and within reach of it.
            let next = x + step;
            let gap = ((next - center).abs() - half).max(Vector::ZERO).length();
            if gap > 0.05 && gap < a + 0.3 {
                x = next;
            }
            let (mut through_grid, mut through_list) = (Vec::new(), Vec::new());
            mesh.touches(x, a, false, |t| through_grid.push(t));
            mesh.touches_near(x, a, false, &mut near, |t| through_list.push(t));
            assert_eq!(through_list, through_grid, "at {x:?}, a = {a}");
            touching_steps += usize::from(!through_grid.is_empty());
        }
    }
    assert!(
        touching_steps > 10_000,
        "{touching_steps} steps touched the box"
    );
}

#[test]
fn a_meshed_box_encloses_what_the_analytic_box_leaves_to_the_particles_everywhere() {
    // Points anywhere around and inside a meshed box, far from it (where the grid's regions
    // of free cells decide) and close to it (where the nearest face does): the box as an
    // obstacle leaves its outside to the particles, the same triangles wound the other way
    // (a closed container) its inside. The winding numbers are +1 / -1 inside, 0 outside.
    use rand::{Rng, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let (center, half) = (Vector::new(0.3, -0.2, 1.0), Vector::new(2.0, 1.5, 3.0));
    let obj = box_obj(dir.path(), center, half);
    let text = std::fs::read_to_string(&obj).unwrap();
    let reversed: String = (text.lines())
        .map(|line| match line.strip_prefix("f ") {
            Some(ids) => format!("f {}\n", ids.split(' ').rev().collect::<Vec<_>>().join(" ")),
            None => format!("{line}\n"),
        })
        .collect();
    let inward = dir.path().join("inward.obj");
    std::fs::write(&inward, reversed).unwrap();
    let shape_of = |file: &Path| {
        let scene = scene_with(&format!(
            "shape = \"mesh\"\nfile = \"{}\"\n",
            file.display()
        ));
        scene.boundaries().unwrap()[0].shape.clone()
    };
    let (obstacle, container) = (shape_of(&obj), shape_of(&inward));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut near = 0;
    for _ in 0..4000 {
        let x = center
            + (2.0 * half + Vector::splat(2.0))
                * Vector::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                / 2.0;
        let depth = (half - (x - center).abs()).min_element();
        if depth.abs() < 1e-6 {
            continue;
        }
        near += (depth.abs() < 0.5) as usize;
        let inside = depth > 0.0;
        assert_eq!(obstacle.encloses(x), !inside, "obstacle at {x:?}");
        assert_eq!(container.encloses(x), inside, "container at {x:?}");
        let bnp::boundary::Shape::Mesh { mesh, .. } = &container else {
            unreachable!()
        };
        let w = mesh.winding_number(x);
        assert!(
            (w - if inside { -1.0 } else { 0.0 }).abs() < 1e-9,
            "w {w} at {x:?}"
        );
    }
    assert!(near > 300, "only {near} points near the faces");
    let (lo, hi) = container.inside_bounds();
    assert!((lo - (center - half)).length() < 1e-12 && (hi - (center + half)).length() < 1e-12);
    assert!(!obstacle.inside_bounds().0.is_finite());
}

#[test]
fn prepare_fills_a_mesh_tube_on_a_floor_and_leaves_a_mesh_obstacle_out() {
    // A tube of radius 4 d0 meshed as 40 x 10 quads facing its axis, on a floor: `bnp
    // prepare`'s lattice fills it (the mesh faces inwards, so its box bounds the lattice),
    // and the scene's own packing check accepts every site: inside the tube, clear of it.
    let dir = tempfile::tempdir().unwrap();
    let tube = dir.path().join("tube.obj");
    std::fs::write(&tube, bnp::bench::mesh::tube_obj(4.0, 20.0, 40, 10)).unwrap();
    let text = format!(
        "[run]\nduration = 1\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 300\n\
         [[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n\
         [[boundary]]\nname = \"tube\"\nshape = \"mesh\"\nfile = \"{}\"\n",
        tube.display()
    );
    let scene = Scene::from_toml_str(&text, Path::new("tube.toml")).unwrap();
    let bed = bnp::prepare::lattice_bed_with(&scene, 1, bnp::prepare::Layout::Mixed).unwrap();
    assert_eq!(bed.len(), 300);
    assert!(bed
        .iter()
        .all(|p| p.position.x.hypot(p.position.y) < 4.0 - 0.5));
    LoadedScene::from_parts(scene.clone(), bed.clone())
        .expect("every site inside the tube and clear of it");

    // A particle far outside the tube, where no triangle is near, is still outside it.
    let mut astray = bed;
    astray[0].position = Vector::new(9.0, 0.0, 10.0);
    let refused = LoadedScene::from_parts(scene, astray)
        .unwrap_err()
        .to_string();
    assert!(refused.contains("outside boundary `tube`"), "{refused}");
    assert!(
        !refused.contains("wound"),
        "the tube faces the right way: {refused}"
    );

    // The meshed box faces outwards: an obstacle bounds nothing, so a scene of it alone has
    // no container to fill.
    let obstacle = box_obj(dir.path(), Vector::ZERO, Vector::splat(1.0));
    let scene = scene_with(&format!(
        "shape = \"mesh\"\nfile = \"{}\"\n",
        obstacle.display()
    ));
    let refused = bnp::prepare::lattice_bed_with(&scene, 1, bnp::prepare::Layout::Mixed);
    assert!(refused.unwrap_err().to_string().contains("do not enclose"));
    // A sphere put inside it (as in a container wound the wrong way round) is refused with
    // the winding named.
    let inside = common::particle(1, "small", 0.5, Vector::ZERO, Vector::ZERO);
    let refused = LoadedScene::from_parts(scene.clone(), vec![inside])
        .unwrap_err()
        .to_string();
    assert!(
        refused.contains("outside boundary `ramp`") && refused.contains("wound as an obstacle"),
        "{refused}"
    );
}

#[test]
fn an_stl_file_gives_the_mesh_its_obj_gives() {
    let dir = tempfile::tempdir().unwrap();
    let obj = box_obj(dir.path(), Vector::ZERO, Vector::new(1.0, 2.0, 0.5));
    let from_obj = scene_with(&format!("shape = \"mesh\"\nfile = \"{}\"\n", obj.display()))
        .boundaries()
        .unwrap();
    let bnp::boundary::Shape::Mesh { mesh, .. } = &from_obj[0].shape else {
        panic!("a mesh")
    };
    let triangles: Vec<stl_io::Triangle> = (mesh.triangles.iter())
        .map(|t| {
            let v = t.map(|k| {
                let p = mesh.vertices[k as usize];
                stl_io::Vertex::new([p.x as f32, p.y as f32, p.z as f32])
            });
            stl_io::Triangle {
                normal: stl_io::Normal::new([0.0; 3]),
                vertices: v,
            }
        })
        .collect();
    let stl = dir.path().join("box.stl");
    stl_io::write_stl(&mut std::fs::File::create(&stl).unwrap(), triangles.iter()).unwrap();
    let from_stl = scene_with(&format!("shape = \"mesh\"\nfile = \"{}\"\n", stl.display()))
        .boundaries()
        .unwrap();
    let mut t = (Vec::new(), Vec::new());
    let x = Vector::new(1.3, 0.2, 0.1);
    from_obj[0].shape.touches(x, 0.5, &mut t.0);
    from_stl[0].shape.touches(x, 0.5, &mut t.1);
    assert_eq!(t.0.len(), 1);
    assert!((t.0[0].overlap - t.1[0].overlap).abs() < 1e-6, "{t:?}");
}

#[test]
fn bad_meshes_are_refused_naming_the_file_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let refused = |file: &Path| -> String {
        scene_with(&format!(
            "shape = \"mesh\"\nfile = \"{}\"\n",
            file.display()
        ))
        .validate()
        .unwrap_err()
        .to_string()
    };
    let missing = dir.path().join("nowhere.obj");
    let e = refused(&missing);
    assert!(
        e.contains("boundary.ramp.file") && e.contains("nowhere.obj"),
        "{e}"
    );

    let garbage = dir.path().join("garbage.stl");
    std::fs::write(&garbage, "solid x\nthis is not an stl\n").unwrap();
    let e = refused(&garbage);
    assert!(
        e.contains("garbage.stl") && e.contains("cannot read"),
        "{e}"
    );

    let degenerate = dir.path().join("degenerate.obj");
    std::fs::write(&degenerate, "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    let e = refused(&degenerate);
    assert!(e.contains("triangle 1") && e.contains("degenerate"), "{e}");

    let nan = dir.path().join("nan.obj");
    std::fs::write(&nan, "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n").unwrap();
    let e = refused(&nan);
    assert!(e.contains("vertex 2") && e.contains("not finite"), "{e}");

    // One face of a closed box wound the wrong way: the two triangles along each of its
    // edges then run the same way; refused naming a pair (the flipped one is 12).
    let flipped = |name: &str, text: String, line: usize| {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let ids: Vec<&str> = lines[line].trim_start_matches("f ").split(' ').collect();
        lines[line] = format!(
            "f {}",
            ids.iter().rev().cloned().collect::<Vec<_>>().join(" ")
        );
        let path = dir.path().join(name);
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        path
    };
    let cube = std::fs::read_to_string(box_obj(
        dir.path(),
        Vector::new(0.0, 0.0, 5.0),
        Vector::splat(4.0),
    ))
    .unwrap();
    let last_face = cube.lines().count() - 1;
    let e = refused(&flipped("one_flipped.obj", cube.clone(), last_face));
    assert!(
        e.contains("one_flipped.obj")
            && e.contains("triangles")
            && e.contains(" and 12 ")
            && e.contains("face opposite ways"),
        "{e}"
    );
    // An open mesh too: the two triangles of a square ramp disagreeing.
    let square = "v 0 0 0\nv 4 0 0\nv 4 4 1\nv 0 4 1\nf 1 2 3\nf 1 3 4\n".to_string();
    let e = refused(&flipped("open_flipped.obj", square, 5));
    assert!(e.contains("triangles 1 and 2"), "{e}");

    let other = dir.path().join("drum.ply");
    std::fs::write(&other, "ply\n").unwrap();
    let e = refused(&other);
    assert!(e.contains(".obj or .stl"), "{e}");

    let e = scene_with("shape = \"mesh\"\n")
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("boundary.ramp.file") && e.contains("needs"),
        "{e}"
    );
}
