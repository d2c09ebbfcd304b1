//! `visualization_msgs`: `Marker`, `MarkerArray` and the small types a marker
//! holds (ROS 2 Jazzy `visualization_msgs/msg/*.msg`), what RViz and Foxglove
//! draw. Built from a model by the `markers` crate.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::{Point, Pose, Vector3};
use crate::message::ros_message;
use crate::sensor_msgs::CompressedImage;
use crate::std_msgs::{ColorRGBA, Header};

/// `visualization_msgs/Marker` (Jazzy):
/// ```text
/// std_msgs/Header header
/// string ns
/// int32 id
/// int32 type
/// int32 action
/// geometry_msgs/Pose pose
/// geometry_msgs/Vector3 scale
/// std_msgs/ColorRGBA color
/// builtin_interfaces/Duration lifetime
/// bool frame_locked
/// geometry_msgs/Point[] points
/// std_msgs/ColorRGBA[] colors
/// string texture_resource
/// sensor_msgs/CompressedImage texture
/// UVCoordinate[] uv_coordinates
/// string text
/// string mesh_resource
/// MeshFile mesh_file
/// bool mesh_use_embedded_materials
/// ```
/// A marker is identified by `(ns, id)`: a new one with the same pair replaces it;
/// [`Marker::DELETE`] removes it, [`Marker::DELETEALL`] every marker of the topic.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Frame and stamp of `pose` and `points`.
    pub header: Header,
    /// Namespace: with `id`, the marker's identity.
    pub ns: String,
    /// Identity within `ns`.
    pub id: i32,
    /// One of the shape constants ([`Marker::SPHERE`], ...).
    #[serde(rename = "type")]
    pub kind: i32,
    /// [`Marker::ADD`], [`Marker::DELETE`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose of the shape in `header.frame_id`.
    pub pose: Pose,
    /// Size: the diameters of a sphere's axes; an arrow's shaft diameter, head
    /// diameter and head length; a line's width (x); a text's height (z).
    pub scale: Vector3,
    /// Colour, components in `[0, 1]`.
    pub color: ColorRGBA,
    /// How long the marker lives; zero: until replaced or deleted.
    pub lifetime: Duration,
    /// Re-transformed into its frame every frame.
    pub frame_locked: bool,
    /// Points of lines, lists and arrows (in the marker's pose).
    pub points: Vec<Point>,
    /// Per-point colours: empty, or one per point.
    pub colors: Vec<ColorRGBA>,
    /// Texture of a mesh (Jazzy).
    pub texture_resource: String,
    /// Embedded texture (Jazzy).
    pub texture: CompressedImage,
    /// Texture coordinates (Jazzy).
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text of a [`Marker::TEXT_VIEW_FACING`].
    pub text: String,
    /// Mesh URI of a [`Marker::MESH_RESOURCE`].
    pub mesh_resource: String,
    /// Embedded mesh (Jazzy).
    pub mesh_file: MeshFile,
    /// Use the mesh's own materials.
    pub mesh_use_embedded_materials: bool,
}
ros_message!(Marker, "visualization_msgs", "Marker");

impl Marker {
    /// An arrow (from `points[0]` to `points[1]` when given).
    pub const ARROW: i32 = 0;
    /// A box.
    pub const CUBE: i32 = 1;
    /// An ellipsoid: `scale` holds its three diameters along the pose's axes.
    pub const SPHERE: i32 = 2;
    /// A cylinder.
    pub const CYLINDER: i32 = 3;
    /// A polyline through `points`.
    pub const LINE_STRIP: i32 = 4;
    /// Line segments, two `points` each.
    pub const LINE_LIST: i32 = 5;
    /// Spheres at `points`.
    pub const SPHERE_LIST: i32 = 7;
    /// Text that always faces the viewer.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// A mesh from `mesh_resource` or `mesh_file`.
    pub const MESH_RESOURCE: i32 = 10;
    /// Add or replace.
    pub const ADD: i32 = 0;
    /// Remove the marker `(ns, id)`.
    pub const DELETE: i32 = 2;
    /// Remove every marker of the topic (RViz: of the display).
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/MarkerArray`: `Marker[] markers`, applied in order.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}
ros_message!(MarkerArray, "visualization_msgs", "MarkerArray");

/// `visualization_msgs/UVCoordinate`: `float32 u`, `float32 v`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// u.
    pub u: f32,
    /// v.
    pub v: f32,
}
ros_message!(UVCoordinate, "visualization_msgs", "UVCoordinate");

/// `visualization_msgs/MeshFile`: `string filename`, `uint8[] data`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// Name, for its format.
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}
ros_message!(MeshFile, "visualization_msgs", "MeshFile");
