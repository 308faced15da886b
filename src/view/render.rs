//! `bnp render`: PNG frames (and an animated GIF) of a run's frame file for slides, drawn in
//! Rust with tiny-skia, no browser or ParaView: spheres shaded by depth and lit from the top
//! left, the container's outline, the strong force chains if asked, a caption with t and
//! the cycle (DejaVu Sans Mono, vendored).

use crate::output::FrameFile;
use crate::output::{ViewFrame, ViewMeta};
use std::path::{Path, PathBuf};
use tiny_skia::{
    Color, FillRule, GradientStop, Paint, PathBuilder, Pixmap, Point, RadialGradient, SpreadMode,
    Stroke, Transform,
};

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Projection {
    /// From the side (along +y): every sphere, the front ones over the back ones.
    Side,
    /// From the side with the front half (y < 0) of the small spheres cut away, so the
    /// intruder and the bed's inside show.
    Cutaway,
    /// From above.
    Top,
}

/// What `bnp render` draws.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// Every this many frames of the frame file.
    pub every: usize,
    /// The camera.
    pub projection: Projection,
    /// Width and height, pixels.
    pub size: (u32, u32),
    /// Draw the strong force chains.
    pub chains: bool,
    /// Also write `frames.gif` of the rendered frames.
    pub gif: bool,
}

/// Caption height, pixels.
const CAPTION: f32 = 28.0;
const FONT: &[u8] = include_bytes!("assets/vendor/DejaVuSansMono.ttf");
/// Species colours (the page's too), sRGB.
const PALETTE: [[u8; 3]; 6] = [
    [70, 130, 200],
    [230, 120, 40],
    [90, 170, 90],
    [200, 70, 90],
    [150, 110, 200],
    [200, 180, 60],
];

/// Renders every `options.every`-th frame of the run in `dir` into `out` as
/// `frame_NNNNN.png` (and `frames.gif`); returns the files written.
pub fn render_run(dir: &Path, out: &Path, options: &RenderOptions) -> Result<Vec<PathBuf>, String> {
    let (width, height) = options.size;
    if width < 64 || height < 64 || width > 8192 || height > 8192 {
        return Err(format!(
            "--size {width}x{height}: give a width and a height of 64 to 8192 pixels, e.g. 800x600"
        ));
    }
    let mut frames = FrameFile::open(dir)?;
    if frames.is_empty() {
        return Err(format!(
            "{} has a frame file with no whole frame yet",
            dir.display()
        ));
    }
    // Pictures of an earlier render left beside new ones would pass for this run's.
    if let Some(old) = std::fs::read_dir(out).ok().and_then(|entries| {
        entries
            .filter_map(Result::ok)
            .map(|e| e.file_name())
            .find(|name| {
                let name = name.to_string_lossy();
                name == "frames.gif" || (name.starts_with("frame_") && name.ends_with(".png"))
            })
    }) {
        return Err(format!(
            "{} holds an earlier render ({}); choose a new --out directory, or remove it first",
            out.display(),
            old.to_string_lossy()
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let mut written = Vec::new();
    let mut gif_frames = Vec::new();
    for k in (0..frames.len()).step_by(options.every.max(1)) {
        let frame = frames.frame(k)?;
        let pixmap = render_frame(&frames.meta, &frame, options);
        let path = out.join(format!("frame_{k:05}.png"));
        let png = pixmap.encode_png().map_err(|e| e.to_string())?;
        std::fs::write(&path, png).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        written.push(path);
        if options.gif {
            gif_frames.push(pixmap);
        }
    }
    if options.gif {
        let path = out.join("frames.gif");
        write_gif(&path, &gif_frames)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// Frame `k` of the run in `dir` as a PNG (negative `k` counts from the last frame, -1 the
/// last): one picture for a notebook or a slide.
pub fn render_png(dir: &Path, k: i64, options: &RenderOptions) -> Result<Vec<u8>, String> {
    let mut frames = FrameFile::open(dir)?;
    let n = frames.len() as i64;
    let index = if k < 0 { n + k } else { k };
    if !(0..n).contains(&index) {
        return Err(format!(
            "frame {k}: {} holds {n} frames (0 to {}, or -1 for the last)",
            dir.display(),
            n - 1
        ));
    }
    let frame = frames.frame(index as usize)?;
    let pixmap = render_frame(&frames.meta, &frame, options);
    pixmap.encode_png().map_err(|e| e.to_string())
}

/// An animated GIF of `frames`, at 10 frames per second, looping.
fn write_gif(path: &Path, frames: &[Pixmap]) -> Result<(), Box<dyn std::error::Error>> {
    let Some(first) = frames.first() else {
        return Ok(());
    };
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    let (w, h) = (first.width() as u16, first.height() as u16);
    let mut encoder = gif::Encoder::new(file, w, h, &[])?;
    encoder.set_repeat(gif::Repeat::Infinite)?;
    for pixmap in frames {
        // Opaque pixels: premultiplied RGBA is plain RGBA.
        let mut rgba = pixmap.data().to_vec();
        let mut frame = gif::Frame::from_rgba_speed(w, h, &mut rgba, 10);
        frame.delay = 10;
        encoder.write_frame(&frame)?;
    }
    Ok(())
}

/// World-to-pixel mapping of one projection: screen axes and the depth axis.
struct Camera {
    projection: Projection,
    scale: f32,
    /// World coordinates at the picture's left and top.
    left: f32,
    top: f32,
}

impl Camera {
    fn new(meta: &ViewMeta, options: &RenderOptions) -> Camera {
        let (w, h) = (options.size.0 as f32, options.size.1 as f32 - CAPTION);
        let r = meta.container_radius as f32 + 1.0;
        let (span_x, span_y, left, top) = match options.projection {
            Projection::Top => (2.0 * r, 2.0 * r, -r, r),
            _ => {
                let z_top = meta.view_height as f32 + 1.0;
                let z_bottom = meta.view_bottom as f32;
                (2.0 * r, z_top - z_bottom, -r, z_top)
            }
        };
        let scale = (w / span_x).min(h / span_y);
        // Centre the picture horizontally.
        let left = left - (w / scale - span_x) / 2.0;
        Camera {
            projection: options.projection,
            scale,
            left,
            top,
        }
    }

    /// Pixel position of a world point, and its depth (larger: farther).
    fn project(&self, p: [f32; 3]) -> (f32, f32, f32) {
        let (u, v, depth) = match self.projection {
            Projection::Top => (p[0], p[1], -p[2]),
            _ => (p[0], p[2], p[1]),
        };
        (
            (u - self.left) * self.scale,
            CAPTION + (self.top - v) * self.scale,
            depth,
        )
    }
}

/// One frame as a picture.
pub fn render_frame(meta: &ViewMeta, frame: &ViewFrame, options: &RenderOptions) -> Pixmap {
    let (width, height) = options.size;
    let mut pixmap = Pixmap::new(width, height).expect("a checked size");
    pixmap.fill(Color::from_rgba8(250, 250, 248, 255));
    let camera = Camera::new(meta, options);
    // The frame's particle k is the meta's particle frame.meta_index(k) (a sink may have
    // taken some); one the meta does not hold (a damaged file) is not drawn.
    let species = |k: usize| meta.species.get(frame.meta_index(k)).copied();
    let visible = |k: usize| {
        species(k).is_some()
            && (options.projection != Projection::Cutaway
                || frame.positions[k][1] >= 0.0
                || species(k) == meta.large_species)
    };
    let mut order: Vec<(usize, f32)> = (0..frame.positions.len())
        .filter(|&k| visible(k))
        .map(|k| (k, camera.project(frame.positions[k]).2))
        .collect();
    order.sort_by(|a, b| b.1.total_cmp(&a.1));
    let (near, far) = order
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &(_, d)| {
            (a.min(d), b.max(d))
        });
    draw_container(&mut pixmap, meta, frame, &camera);
    // The bodies' triangles go in among the spheres, far to near.
    let triangles = body_triangles(meta, frame, &camera);
    let mut next_triangle = triangles.iter().peekable();
    for &(k, depth) in &order {
        while let Some(t) = next_triangle.next_if(|t| t.depth >= depth) {
            draw_triangle(&mut pixmap, t);
        }
        let (x, y, _) = camera.project(frame.positions[k]);
        let r = meta.radius[frame.meta_index(k)] * camera.scale;
        let light = 1.0 - 0.55 * (depth - near) / (far - near).max(1e-6);
        let base = PALETTE[meta.species[frame.meta_index(k)] as usize % PALETTE.len()];
        draw_sphere(&mut pixmap, x, y, r, base, light);
    }
    for t in next_triangle {
        draw_triangle(&mut pixmap, t);
    }
    if options.chains {
        draw_chains(&mut pixmap, frame, &camera, &visible);
    }
    // A still scene's unit is t0 itself: its time once.
    let caption = match meta.unit_name.as_str() {
        "t0" => format!("{}   t = {:.2} t0", meta.scene, frame.t),
        unit => format!(
            "{}   t = {:.2} t0   {unit} {:.3}",
            meta.scene, frame.t, frame.scene_time
        ),
    };
    if let Some(band) = tiny_skia::Rect::from_xywh(0.0, 0.0, width as f32, CAPTION) {
        let paint = solid(250, 250, 248, 235);
        pixmap.fill_rect(band, &paint, Transform::identity(), None);
    }
    draw_text(&mut pixmap, &caption, 8.0, CAPTION - 8.0, 18.0);
    pixmap
}

/// One triangle of a body's surface on the picture.
struct Triangle {
    corners: [(f32, f32); 3],
    depth: f32,
    colour: [u8; 3],
    /// Lambert shading, 0-1.
    light: f32,
}

/// The bodies' surfaces at the frame's poses as projected triangles, far to near.
fn body_triangles(meta: &ViewMeta, frame: &ViewFrame, camera: &Camera) -> Vec<Triangle> {
    let sun = {
        let s = [-1.0f32, -2.0, 3.0];
        let l = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        s.map(|c| c / l)
    };
    let mut triangles = Vec::new();
    for (k, (mesh, pose)) in meta.bodies.iter().zip(&frame.bodies).enumerate() {
        let q = rapier3d_f64::math::Rotation::from_xyzw(
            pose[4] as f64,
            pose[5] as f64,
            pose[6] as f64,
            pose[3] as f64,
        );
        let shift = rapier3d_f64::math::Vector::new(pose[0] as f64, pose[1] as f64, pose[2] as f64);
        let world: Vec<rapier3d_f64::math::Vector> = (mesh.positions.chunks(3))
            .map(|v| {
                q * rapier3d_f64::math::Vector::new(v[0] as f64, v[1] as f64, v[2] as f64) + shift
            })
            .collect();
        for t in mesh.triangles.chunks(3) {
            let [a, b, c] = [0, 1, 2].map(|k| world[t[k] as usize]);
            let normal = (b - a).cross(c - a).normalize_or_zero();
            let lit =
                (normal.x as f32 * sun[0] + normal.y as f32 * sun[1] + normal.z as f32 * sun[2])
                    .abs();
            let projected = [a, b, c].map(|v| camera.project([v.x as f32, v.y as f32, v.z as f32]));
            triangles.push(Triangle {
                corners: projected.map(|(x, y, _)| (x, y)),
                depth: projected.iter().map(|p| p.2).sum::<f32>() / 3.0,
                colour: BODY_COLOURS[k % BODY_COLOURS.len()],
                light: 0.45 + 0.55 * lit,
            });
        }
    }
    triangles.sort_by(|a, b| b.depth.total_cmp(&a.depth));
    triangles
}

/// A body's triangle, flat shaded.
fn draw_triangle(pixmap: &mut Pixmap, t: &Triangle) {
    let mut path = PathBuilder::new();
    path.move_to(t.corners[0].0, t.corners[0].1);
    path.line_to(t.corners[1].0, t.corners[1].1);
    path.line_to(t.corners[2].0, t.corners[2].1);
    path.close();
    let Some(path) = path.finish() else {
        return;
    };
    let mut paint = solid(0, 0, 0, 255);
    paint.set_color(shade(t.colour, t.light));
    pixmap.fill_path(
        &path,
        &paint,
        FillRule::Winding,
        Transform::identity(),
        None,
    );
}

/// The bodies' colours, one per body in the scene's order (the page's).
const BODY_COLOURS: [[u8; 3]; 5] = [
    [200, 120, 60],
    [190, 70, 90],
    [150, 110, 200],
    [90, 160, 90],
    [210, 170, 60],
];

/// An anti-aliased paint of one colour.
fn solid(r: u8, g: u8, b: u8, a: u8) -> Paint<'static> {
    let mut paint = Paint {
        anti_alias: true,
        ..Paint::default()
    };
    paint.set_color_rgba8(r, g, b, a);
    paint
}

fn shade(c: [u8; 3], factor: f32) -> Color {
    let f = |v: u8| ((v as f32 * factor).clamp(0.0, 255.0)) as u8;
    Color::from_rgba8(f(c[0]), f(c[1]), f(c[2]), 255)
}

/// A sphere: a disc lit from the top left, darker with depth.
fn draw_sphere(pixmap: &mut Pixmap, x: f32, y: f32, r: f32, base: [u8; 3], light: f32) {
    let Some(circle) = PathBuilder::from_circle(x, y, r.max(0.5)) else {
        return;
    };
    let highlight = Point::from_xy(x - 0.35 * r, y - 0.35 * r);
    let stops = vec![
        GradientStop::new(0.0, shade(base, 1.45 * light)),
        GradientStop::new(0.6, shade(base, light)),
        GradientStop::new(1.0, shade(base, 0.55 * light)),
    ];
    let mut paint = solid(0, 0, 0, 255);
    match RadialGradient::new(
        highlight,
        Point::from_xy(x, y),
        1.35 * r.max(0.5),
        stops,
        SpreadMode::Pad,
        Transform::identity(),
    ) {
        Some(shader) => paint.shader = shader,
        None => paint.set_color(shade(base, light)),
    }
    pixmap.fill_path(
        &circle,
        &paint,
        FillRule::Winding,
        Transform::identity(),
        None,
    );
}

/// The container: base line and wall outline (side views) or the wall's circle (top); a
/// `[[boundary]]` scene's boundaries as their surfaces' feature edges.
fn draw_container(pixmap: &mut Pixmap, meta: &ViewMeta, frame: &ViewFrame, camera: &Camera) {
    if !meta.boundaries.is_empty() {
        return draw_boundaries(pixmap, meta, frame, camera);
    }
    let r = meta.container_radius as f32;
    let base = frame.base_z as f32;
    let wall_bottom = if meta.wall_moves { base } else { 0.0 };
    let mut path = PathBuilder::new();
    match camera.projection {
        Projection::Top => {
            let (x, y, _) = camera.project([0.0, 0.0, 0.0]);
            path.push_circle(x, y, r * camera.scale);
        }
        _ => {
            let point = |x: f32, z: f32| {
                let (u, v, _) = camera.project([x, 0.0, z]);
                (u, v)
            };
            let top = wall_bottom + meta.container_height as f32;
            for (a, b) in [
                (point(-r, top), point(-r, wall_bottom)),
                (point(r, top), point(r, wall_bottom)),
                (point(-r, base), point(r, base)),
            ] {
                path.move_to(a.0, a.1);
                path.line_to(b.0, b.1);
            }
        }
    }
    if let Some(path) = path.finish() {
        let paint = solid(60, 60, 60, 255);
        let stroke = Stroke {
            width: 2.0,
            ..Stroke::default()
        };
        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }
}

/// The edges of a triangulated surface worth drawing: its rim (an edge of one triangle) and
/// its creases (the two triangles' planes differ by more than a degree), not the diagonals
/// that split a flat face (a box side, a plane) into triangles.
fn feature_edges(positions: &[f32], triangles: &[u32]) -> Vec<(u32, u32)> {
    let vertex = |k: u32| {
        let v = &positions[3 * k as usize..3 * k as usize + 3];
        [v[0] as f64, v[1] as f64, v[2] as f64]
    };
    let normal = |t: &[u32]| {
        let [a, b, c] = [vertex(t[0]), vertex(t[1]), vertex(t[2])];
        let (u, v) = (
            [0, 1, 2].map(|k| b[k] - a[k]),
            [0, 1, 2].map(|k| c[k] - a[k]),
        );
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-300);
        n.map(|x| x / length)
    };
    let mut edges = std::collections::BTreeMap::<(u32, u32), Vec<[f64; 3]>>::new();
    for t in triangles.chunks(3) {
        let n = normal(t);
        for k in 0..3 {
            let (i, j) = (t[k], t[(k + 1) % 3]);
            edges.entry((i.min(j), i.max(j))).or_default().push(n);
        }
    }
    let cos_one_degree = 1f64.to_radians().cos();
    edges
        .into_iter()
        .filter(|(_, normals)| {
            normals.len() != 2 || {
                let (a, b) = (normals[0], normals[1]);
                (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).abs() < cos_one_degree
            }
        })
        .map(|(edge, _)| edge)
        .collect()
}

/// Each boundary's feature edges, thin and light (those moving with the base where it is).
fn draw_boundaries(pixmap: &mut Pixmap, meta: &ViewMeta, frame: &ViewFrame, camera: &Camera) {
    let mut path = PathBuilder::new();
    for b in &meta.boundaries {
        let lift = if b.moves_with_base {
            frame.base_z as f32
        } else {
            0.0
        };
        let point = |k: u32| {
            let v = &b.positions[3 * k as usize..3 * k as usize + 3];
            let (u, w, _) = camera.project([v[0], v[1], v[2] + lift]);
            (u, w)
        };
        for (i, j) in feature_edges(&b.positions, &b.triangles) {
            let (a, c) = (point(i), point(j));
            path.move_to(a.0, a.1);
            path.line_to(c.0, c.1);
        }
    }
    if let Some(path) = path.finish() {
        let stroke = Stroke {
            width: 0.7,
            ..Stroke::default()
        };
        pixmap.stroke_path(
            &path,
            &solid(120, 120, 120, 160),
            &stroke,
            Transform::identity(),
            None,
        );
    }
}

/// The strong force chains, width and colour by F_n over their mean.
fn draw_chains(
    pixmap: &mut Pixmap,
    frame: &ViewFrame,
    camera: &Camera,
    visible: &dyn Fn(usize) -> bool,
) {
    let mean = frame.chains.iter().map(|c| c.2).sum::<f32>() / frame.chains.len().max(1) as f32;
    for &(i, j, force) in &frame.chains {
        let (i, j) = (i as usize, j as usize);
        if i >= frame.positions.len() || j >= frame.positions.len() || !visible(i) || !visible(j) {
            continue;
        }
        let (a, b) = (
            camera.project(frame.positions[i]),
            camera.project(frame.positions[j]),
        );
        let mut path = PathBuilder::new();
        path.move_to(a.0, a.1);
        path.line_to(b.0, b.1);
        let Some(path) = path.finish() else { continue };
        let strength = (force / mean.max(f32::MIN_POSITIVE)).min(4.0);
        let paint = solid(220, (200.0 - 45.0 * strength).max(0.0) as u8, 30, 230);
        let stroke = Stroke {
            width: (0.6 + 0.6 * strength) * camera.scale.min(8.0) / 4.0,
            ..Stroke::default()
        };
        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }
}

/// Dark text with its baseline at `y`.
fn draw_text(pixmap: &mut Pixmap, text: &str, x: f32, y: f32, size: f32) {
    use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
    let font = FontRef::try_from_slice(FONT).expect("the vendored font parses");
    let scale = PxScale::from(size);
    let scaled = font.as_scaled(scale);
    let (width, height) = (pixmap.width() as i32, pixmap.height() as i32);
    let data = pixmap.data_mut();
    let mut pen = x;
    for c in text.chars() {
        let id = font.glyph_id(c);
        let glyph = id.with_scale_and_position(scale, ab_glyph::point(pen, y));
        pen += scaled.h_advance(id);
        let Some(outline) = font.outline_glyph(glyph) else {
            continue;
        };
        let bounds = outline.px_bounds();
        outline.draw(|gx, gy, coverage| {
            let (px, py) = (
                bounds.min.x as i32 + gx as i32,
                bounds.min.y as i32 + gy as i32,
            );
            if px < 0 || py < 0 || px >= width || py >= height {
                return;
            }
            let at = 4 * (py * width + px) as usize;
            for channel in &mut data[at..at + 3] {
                *channel = (*channel as f32 * (1.0 - coverage) + 20.0 * coverage) as u8;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::feature_edges;

    #[test]
    fn flat_faces_lose_their_diagonals_and_creases_keep_theirs() {
        // A square of two triangles: its four sides, not the diagonal 0-2.
        let square = [0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.];
        let edges = feature_edges(&square, &[0, 1, 2, 0, 2, 3]);
        assert_eq!(edges, [(0, 1), (0, 3), (1, 2), (2, 3)]);
        // The same square folded along its diagonal by 10 degrees: the crease is drawn.
        let mut folded = square;
        folded[11] = 10f32.to_radians().tan() * std::f32::consts::SQRT_2 / 2.0;
        assert_eq!(feature_edges(&folded, &[0, 1, 2, 0, 2, 3]).len(), 5);
        // A cube of 12 triangles: its 12 edges.
        let corners: Vec<f32> = (0..8)
            .flat_map(|k| [k & 1, (k >> 1) & 1, (k >> 2) & 1].map(|b| b as f32))
            .collect();
        let faces = [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ];
        let triangles: Vec<u32> = faces
            .iter()
            .flat_map(|[a, b, c, d]| [*a, *b, *c, *a, *c, *d])
            .collect();
        assert_eq!(feature_edges(&corners, &triangles).len(), 12);
    }
}
