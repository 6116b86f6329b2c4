//! The mapping between [`super::Backend`] and a generated message set, written once for both
//! ROS versions: their `geometry_msgs`, `nav_msgs` and `std_msgs` have the same fields except
//! the header's stamp (and ROS 1's `seq`), which each version's module supplies.

/// Implements [`super::Backend`] for `$set` over the message modules `$geometry`, `$nav` and
/// `$std` (in scope at the call). The calling module provides
/// `fn stamp_in(&Header.stamp) -> Option<Stamp>` and `fn header(Stamp, &str) -> Header`, the
/// parts that differ between the versions.
macro_rules! impl_backend {
    ($set:ty, $geometry:ident, $nav:ident, $std:ident) => {
        fn raw(h: &$std::Header, p: &$geometry::Pose) -> $crate::transport::RawPose {
            let (q, o) = (&p.position, &p.orientation);
            $crate::transport::RawPose {
                stamp: stamp_in(&h.stamp),
                position: [q.x, q.y, q.z],
                orientation: [o.x, o.y, o.z, o.w],
            }
        }

        fn pose(position: [f64; 3], yaw: f64) -> $geometry::Pose {
            let [x, y, z, w] = $crate::estimator::quaternion_of_yaw(yaw);
            $geometry::Pose {
                position: $geometry::Point {
                    x: position[0],
                    y: position[1],
                    z: position[2],
                },
                orientation: $geometry::Quaternion { x, y, z, w },
            }
        }

        fn vector(x: f64, y: f64, z: f64) -> $geometry::Vector3 {
            $geometry::Vector3 { x, y, z }
        }

        impl $crate::transport::Backend for $set {
            type PoseStamped = $geometry::PoseStamped;
            type Odometry = $nav::Odometry;
            type Twist = $geometry::Twist;
            type Bool = $std::Bool;
            type Float32 = $std::Float32;
            type Text = $std::String;

            fn pose_in(m: &Self::PoseStamped) -> $crate::transport::RawPose {
                raw(&m.header, &m.pose)
            }

            fn odometry_in(m: &Self::Odometry) -> ($crate::transport::RawPose, [f64; 6]) {
                (raw(&m.header, &m.pose.pose), Self::twist_in(&m.twist.twist))
            }

            fn twist_in(m: &Self::Twist) -> [f64; 6] {
                let (l, a) = (&m.linear, &m.angular);
                [l.x, l.y, l.z, a.x, a.y, a.z]
            }

            fn bool_in(m: &Self::Bool) -> bool {
                m.data
            }

            fn text_in(m: &Self::Text) -> String {
                m.data.clone()
            }

            fn pose_out(
                stamp: $crate::stamp::Stamp,
                frame: &str,
                position: [f64; 3],
                yaw: f64,
            ) -> Self::PoseStamped {
                $geometry::PoseStamped {
                    header: header(stamp, frame),
                    pose: pose(position, yaw),
                }
            }

            fn odometry_out(
                stamp: $crate::stamp::Stamp,
                frame: &str,
                child: &str,
                position: [f64; 3],
                yaw: f64,
                twist: [f64; 6],
            ) -> Self::Odometry {
                $nav::Odometry {
                    header: header(stamp, frame),
                    child_frame_id: child.to_owned(),
                    pose: $geometry::PoseWithCovariance {
                        pose: pose(position, yaw),
                        covariance: [0.0; 36],
                    },
                    twist: $geometry::TwistWithCovariance {
                        twist: Self::twist_out(twist),
                        covariance: [0.0; 36],
                    },
                }
            }

            fn twist_out(u: [f64; 6]) -> Self::Twist {
                $geometry::Twist {
                    linear: vector(u[0], u[1], u[2]),
                    angular: vector(u[3], u[4], u[5]),
                }
            }

            fn float32_out(v: f32) -> Self::Float32 {
                $std::Float32 { data: v }
            }

            fn text_out(s: String) -> Self::Text {
                $std::String { data: s }
            }
        }
    };
}
