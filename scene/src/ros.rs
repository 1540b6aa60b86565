//! The standard ROS 2 messages a scene is made of (as ROS 2 Humble and later define them), each
//! with its CDR encoding: `visualization_msgs/msg/MarkerArray`, `tf2_msgs/msg/TFMessage` and
//! what they contain. Only the fields a scene sets are fields here; the others (a marker's
//! texture and mesh) are written empty.
//!
//! Values are written on a grid finer than anything a viewer shows, so that a recording's
//! compressor finds them (the low bytes of each `float64` are zero): positions and sizes to
//! [`POSITION_STEP`] (2⁻¹⁴ m, 61 µm), quaternion components to [`ROTATION_STEP`] (2⁻¹⁶; the
//! quaternion's norm stays within 2⁻¹⁵ of 1), colours to 1/256 (8 bits a channel).

use crate::cdr::Writer;

/// The grid positions and sizes are written on, m (2⁻¹⁴ m, 61 µm).
pub const POSITION_STEP: f64 = 1.0 / 16384.0;
/// The grid quaternion components are written on (2⁻¹⁶).
pub const ROTATION_STEP: f64 = 1.0 / 65536.0;
/// The grid colour channels are written on (8 bits).
const COLOR_STEP: f32 = 1.0 / 256.0;

/// `v` rounded to the nearest multiple of `step` (a power of two: exact in binary).
fn on_grid(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

/// `builtin_interfaces/Time` from a stamp in ns.
fn time(w: &mut Writer<'_>, stamp_ns: u64) {
    w.i32((stamp_ns / 1_000_000_000).min(i32::MAX as u64) as i32);
    w.u32((stamp_ns % 1_000_000_000) as u32);
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    /// Stamp, ns.
    pub stamp_ns: u64,
    /// Frame the message is in (`map`, `base_link`).
    pub frame_id: &'static str,
}

impl Header {
    fn write(&self, w: &mut Writer<'_>) {
        time(w, self.stamp_ns);
        w.string(self.frame_id);
    }
}

/// `geometry_msgs/Point` (also `Vector3`: the same three `float64`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

impl Point {
    /// The point (x, y, z).
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Point { x, y, z }
    }
    fn write(&self, w: &mut Writer<'_>) {
        for v in [self.x, self.y, self.z] {
            w.f64(on_grid(v, POSITION_STEP));
        }
    }
}

/// A pose in the plane: `geometry_msgs/Pose` with z and a rotation about z only.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Height, m.
    pub z: f64,
    /// Rotation about z, rad, counter-clockwise.
    pub yaw: f64,
}

impl Pose2 {
    /// The pose at (x, y, z) turned by `yaw`.
    pub const fn new(x: f64, y: f64, z: f64, yaw: f64) -> Self {
        Pose2 { x, y, z, yaw }
    }
    /// `geometry_msgs/Pose` (or `Transform`: translation, then the quaternion).
    fn write(&self, w: &mut Writer<'_>) {
        Point::new(self.x, self.y, self.z).write(w);
        let (s, c) = (self.yaw / 2.0).sin_cos();
        for q in [0.0, 0.0, s, c] {
            w.f64(on_grid(q, ROTATION_STEP));
        }
    }
}

/// `std_msgs/ColorRGBA`, each in 0..=1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Color {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

impl Color {
    /// The colour (r, g, b, a).
    pub const fn rgba(r: f32, g: f32, b: f32, a: f32) -> Self {
        Color { r, g, b, a }
    }
    fn write(&self, w: &mut Writer<'_>) {
        for v in [self.r, self.g, self.b, self.a] {
            w.f32((v / COLOR_STEP).round() * COLOR_STEP);
        }
    }
}

/// A marker's `type`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum Shape {
    /// `ARROW`: along +x of its pose, `scale` = (length, width, height).
    Arrow = 0,
    /// `CUBE`.
    Cube = 1,
    /// `SPHERE`.
    Sphere = 2,
    /// `CYLINDER`: along z.
    Cylinder = 3,
    /// `LINE_LIST`: a segment per pair of `points`, `scale.x` wide.
    LineList = 5,
    /// `TEXT_VIEW_FACING`: `text`, `scale.z` high.
    Text = 9,
}

/// `visualization_msgs/Marker` (action `ADD`, which also replaces a marker of the same ns/id).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Frame and stamp.
    pub header: Header,
    /// Namespace; with `id` it names the marker.
    pub ns: &'static str,
    /// Id within the namespace.
    pub id: i32,
    /// Shape.
    pub shape: Shape,
    /// Pose in `header.frame_id`.
    pub pose: Pose2,
    /// Size, m (per shape).
    pub scale: Point,
    /// Colour.
    pub color: Color,
    /// Drawn in its frame as that frame moves (TF looked up each draw, not at the stamp).
    pub frame_locked: bool,
    /// Points of a line list.
    pub points: Vec<Point>,
    /// A colour per point (empty: every point has `color`).
    pub colors: Vec<Color>,
    /// Text of a text marker.
    pub text: String,
}

impl Marker {
    /// A marker of `shape` at `pose`; everything else zero or empty.
    pub fn new(header: Header, ns: &'static str, id: i32, shape: Shape, pose: Pose2) -> Self {
        Marker {
            header,
            ns,
            id,
            shape,
            pose,
            scale: Point::new(1.0, 1.0, 1.0),
            color: Color::rgba(1.0, 1.0, 1.0, 1.0),
            frame_locked: false,
            points: Vec::new(),
            colors: Vec::new(),
            text: String::new(),
        }
    }

    fn write(&self, w: &mut Writer<'_>) {
        self.header.write(w);
        w.string(self.ns);
        w.i32(self.id);
        w.i32(self.shape as i32);
        w.i32(0); // ADD
        self.pose.write(w);
        self.scale.write(w);
        self.color.write(w);
        time(w, 0); // lifetime 0: until replaced
        w.bool(self.frame_locked);
        w.len(self.points.len());
        for p in &self.points {
            p.write(w);
        }
        w.len(self.colors.len());
        for c in &self.colors {
            c.write(w);
        }
        w.string(""); // texture_resource
        Header {
            stamp_ns: 0,
            frame_id: "",
        }
        .write(w); // texture: sensor_msgs/CompressedImage header, format, data
        w.string("");
        w.len(0);
        w.len(0); // uv_coordinates
        w.string(&self.text);
        w.string(""); // mesh_resource
        w.string(""); // mesh_file: filename, data
        w.len(0);
        w.bool(false); // mesh_use_embedded_materials
    }
}

/// Appends the CDR of a `visualization_msgs/msg/MarkerArray` of `markers` to `out`.
pub fn marker_array(markers: &[Marker], out: &mut Vec<u8>) {
    let mut w = Writer::new(out);
    w.len(markers.len());
    for m in markers {
        m.write(&mut w);
    }
}

/// One `geometry_msgs/TransformStamped`: `child` is at `pose` in `header.frame_id`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Parent frame and stamp.
    pub header: Header,
    /// Child frame.
    pub child: &'static str,
    /// The child's pose in the parent frame.
    pub pose: Pose2,
}

/// Appends the CDR of a `tf2_msgs/msg/TFMessage` of `transforms` to `out`.
pub fn tf_message(transforms: &[Transform], out: &mut Vec<u8>) {
    let mut w = Writer::new(out);
    w.len(transforms.len());
    for t in transforms {
        t.header.write(&mut w);
        w.string(t.child);
        t.pose.write(&mut w);
    }
}
