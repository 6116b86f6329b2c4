//! ROS 1: roslibrust's native backend (XML-RPC to the master, TCPROS to the peers), talking
//! to a stock `roscore` and to rospy/roscpp nodes. The message types are generated from the
//! committed ROS 1 definitions (`msg/ros1`), so their md5sums are those of the ROS
//! installation.

use roslibrust::codegen::integral_types::Time;

use crate::msg::ros1::{geometry_msgs, nav_msgs, std_msgs};
use crate::stamp::Stamp;

/// The node type of the ROS 1 backend.
pub type Node = roslibrust::ros1::NodeHandle;

/// Connects to the master at `master_uri` as node `name` (a global name, e.g.
/// `/denmpc_controller`). The node advertises the host of `ROS_HOSTNAME` or `ROS_IP`.
pub async fn connect(master_uri: &str, name: &str) -> Result<Node, String> {
    Node::new(master_uri, name)
        .await
        .map_err(|e| format!("connecting to the ROS master at {master_uri}: {e}"))
}

/// The ROS 1 message set.
#[derive(Debug)]
pub struct Ros1;

/// ROS 1 `time` is two `uint32` on the wire (roslibrust holds them as `i32` bit patterns).
fn stamp_in(t: &Time) -> Option<Stamp> {
    Stamp::new(i64::from(t.secs as u32), t.nsecs as u32).ok()
}

fn stamp_out(s: Stamp) -> Time {
    Time {
        secs: s.sec() as u32 as i32,
        nsecs: s.nsec() as i32,
    }
}

fn header(stamp: Stamp, frame: &str) -> std_msgs::Header {
    std_msgs::Header {
        seq: 0,
        stamp: stamp_out(stamp),
        frame_id: frame.to_owned(),
    }
}

impl_backend!(Ros1, geometry_msgs, nav_msgs, std_msgs);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transport::Backend;
    use roslibrust::RosMessageType;

    /// The md5sums `rosmsg md5` prints for these types: the generated definitions are those of
    /// the ROS installation, so stock nodes accept the connection headers.
    #[test]
    fn md5sums_match_ros() {
        let md5 = |d: roslibrust::MessageDescriptor| d.md5sum;
        assert_eq!(
            md5(geometry_msgs::PoseStamped::DESCRIPTION),
            "d3812c3cbc69362b77dc0b19b345f8f5"
        );
        assert_eq!(
            md5(geometry_msgs::Twist::DESCRIPTION),
            "9f195f881246fdfa2798d1d3eebca84a"
        );
        assert_eq!(
            md5(std_msgs::Bool::DESCRIPTION),
            "8b94c1b53db61fb6aed406028ad6332a"
        );
        assert_eq!(
            md5(std_msgs::Float32::DESCRIPTION),
            "73fcbf46b49191e672908e50842a83d4"
        );
        assert_eq!(
            md5(std_msgs::String::DESCRIPTION),
            "992ce8a1687cec8c8bd883ec73ca41d1"
        );
        assert_eq!(
            md5(nav_msgs::Odometry::DESCRIPTION),
            "cd5e73d190d741a2f92e81eda573aca7"
        );
    }

    #[test]
    fn stamps_are_unsigned_on_the_wire() {
        // 2106 is past i32 seconds but inside ROS 1's uint32.
        let s = Stamp::new(3_000_000_000, 999_999_999).unwrap();
        let t = stamp_out(s);
        assert!(t.secs < 0);
        assert_eq!(stamp_in(&t), Some(s));
        let bad = Time {
            secs: 1,
            nsecs: 1_000_000_000,
        };
        assert_eq!(stamp_in(&bad), None);
        let p = Ros1::pose_out(s, "world", [1.0, 2.0, 3.0], 0.5);
        let r = Ros1::pose_in(&p);
        assert_eq!(r.stamp, Some(s));
        assert!((r.target().unwrap().1 - 0.5).abs() < 1e-12);
    }
}
