//! ROS 2: roslibrust's native backend over rmw_zenoh (hiroz), with the ROS 2 message
//! definitions (`msg/ros2`: RIHS01 type hashes, CDR). By default a node connects to a Zenoh
//! router at `tcp/localhost:7447`, as `rmw_zenoh_cpp` nodes do (`ros2 run rmw_zenoh_cpp
//! rmw_zenohd`); [`ZenohOptions`] changes the endpoints, e.g. for peer-to-peer operation.

use roslibrust::hiroz::Builder;
use roslibrust::hiroz::context::{ZContext, ZContextBuilder};

use crate::msg::ros2::builtin_interfaces::Time;
use crate::msg::ros2::{geometry_msgs, nav_msgs, std_msgs};
use crate::stamp::Stamp;

/// The node type of the ROS 2 backend.
pub type Node = roslibrust::hiroz::ZenohClient;

/// Zenoh session endpoints.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ZenohOptions {
    /// Endpoints to connect to (default: the rmw_zenoh router `tcp/localhost:7447`).
    pub connect: Vec<String>,
    /// Endpoints to listen on (default: rmw_zenoh's `tcp/localhost:0`).
    pub listen: Vec<String>,
    /// ROS domain id.
    pub domain_id: usize,
}

/// A ROS 2 node and the Zenoh context it lives in.
pub struct Ros2Node {
    /// The node (roslibrust's `TopicProvider`).
    pub node: Node,
    /// Keeps the Zenoh session open.
    pub context: ZContext,
}

/// Opens a Zenoh session (call outside the async runtime: it waits for the session) and
/// creates node `name` (a ROS 2 node name, without a leading `/`) on `rt`.
pub fn connect(
    rt: &tokio::runtime::Runtime,
    options: &ZenohOptions,
    name: &str,
) -> Result<Ros2Node, String> {
    let mut b = ZContextBuilder::default().with_domain_id(options.domain_id);
    if !options.connect.is_empty() {
        b = b.with_connect_endpoints(options.connect.clone());
    }
    if !options.listen.is_empty() {
        b = b.with_listen_endpoints(options.listen.clone());
    }
    let context = b
        .build()
        .map_err(|e| format!("opening the Zenoh session: {e}"))?;
    let node = rt
        .block_on(Node::new(&context, name.trim_start_matches('/')))
        .map_err(|e| format!("creating the ROS 2 node: {e}"))?;
    Ok(Ros2Node { node, context })
}

/// The ROS 2 message set.
#[derive(Debug)]
pub struct Ros2;

/// `builtin_interfaces/Time`: `int32 sec`, `uint32 nanosec`.
fn stamp_in(t: &Time) -> Option<Stamp> {
    Stamp::new(i64::from(t.sec), t.nanosec).ok()
}

fn stamp_out(s: Stamp) -> Time {
    Time {
        sec: i32::try_from(s.sec()).unwrap_or(i32::MAX),
        nanosec: s.nsec(),
    }
}

fn header(stamp: Stamp, frame: &str) -> std_msgs::Header {
    std_msgs::Header {
        stamp: stamp_out(stamp),
        frame_id: frame.to_owned(),
    }
}

impl_backend!(Ros2, geometry_msgs, nav_msgs, std_msgs);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::Backend;
    use roslibrust::RosMessageType;

    fn hex(h: &[u8; 32]) -> String {
        h.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The RIHS01 hashes that ROS 2 (Jazzy) nodes announce in their rmw_zenoh key
    /// expressions: the committed ROS 2 definitions match the upstream ones.
    #[test]
    fn type_hashes_match_ros2() {
        let d = geometry_msgs::Twist::DESCRIPTION;
        assert_eq!(d.ros2_type_name, "geometry_msgs::msg::dds_::Twist_");
        assert_eq!(
            hex(d.ros2_hash),
            "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
        assert_eq!(
            hex(std_msgs::String::DESCRIPTION.ros2_hash),
            "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        // Published only as a prefix; it covers Header (builtin_interfaces/Time) and Pose.
        assert!(
            hex(geometry_msgs::PoseStamped::DESCRIPTION.ros2_hash).starts_with("10f3786d7d40fd2b")
        );
    }

    #[test]
    fn stamps_are_signed_seconds_and_unsigned_nanoseconds() {
        let s = Stamp::new(1_700_000_000, 999_999_999).unwrap();
        assert_eq!(stamp_in(&stamp_out(s)), Some(s));
        let p = Ros2::pose_out(s, "world", [1.0, 2.0, 3.0], -0.5);
        let r = Ros2::pose_in(&p);
        assert_eq!(r.stamp, Some(s));
        assert!((r.target().unwrap().1 + 0.5).abs() < 1e-12);
    }
}
