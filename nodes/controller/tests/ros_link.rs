//! The two ends of the robot link find each other over loopback and exchange every message
//! type with its values intact.

use std::time::{Duration, Instant};

use predator_controller::ros::msg::{LaserScan, Odometry, Quaternion};
use predator_controller::ros::tap::{Heard, LinkTopics, RobotTap};
use predator_controller::ros::{ControllerLink, RobotLink, Ros2Params};

/// A domain of its own for this test process (and the next one for the second test), so
/// parallel test runs do not meet: 100..=119, apart from the system tests' 120..=199 and the
/// chase bench's 200..=229.
fn private_domain() -> u16 {
    100 + (std::process::id() % 10) as u16 * 2
}

fn wait_for<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn controller_and_robot_exchange_twist_scan_and_odometry_on_loopback() {
    let domain = private_domain();
    let params = Ros2Params {
        domain_id: Some(domain),
        namespace: "/robot".into(),
        ..Ros2Params::default()
    };
    let controller = ControllerLink::connect(&params).unwrap();
    let mut robot = RobotLink::connect(&params, domain, "test_robot").unwrap();
    let topics = LinkTopics {
        cmd_vel: "/robot/cmd_vel".into(),
        scan: "/robot/scan".into(),
        odom: "/robot/odom".into(),
    };
    let mut tap = RobotTap::connect(domain, true, &topics, "test_listener").unwrap();

    let scan = LaserScan {
        angle_min: -1.0,
        angle_max: 1.0,
        angle_increment: 0.5,
        range_min: 0.1,
        range_max: 20.0,
        ranges: vec![1.0, 2.0, f32::INFINITY, 4.0, 5.0],
        ..LaserScan::default()
    };
    let mut odom = Odometry::default();
    odom.pose.pose.orientation = Quaternion::from_yaw(0.75);

    // Discovery takes some 100 ms; best-effort samples sent before it are lost, so keep sending.
    let got = wait_for("a scan at the controller", || {
        robot.send_scan(scan.clone()).unwrap();
        robot.send_odom(odom.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        controller.take_scan()
    });
    assert_eq!(got.ranges[..2], scan.ranges[..2]);
    assert!(got.ranges[2].is_infinite());
    assert_eq!(got.angle_increment, 0.5);
    let got = wait_for("odometry at the controller", || {
        robot.send_odom(odom.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        controller.take_odom()
    });
    assert!((got.pose.pose.orientation.yaw() - 0.75).abs() < 1e-12);

    let twist = wait_for("a twist at the robot", || {
        controller.send(1.25, -0.5).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        robot.take_cmd_vel()
    });
    assert_eq!((twist.linear.x, twist.angular.z), (1.25, -0.5));
    assert_eq!((twist.linear.y, twist.angular.x), (0.0, 0.0));

    // The listener heard all three, values intact, without taking part.
    let mut heard = Vec::new();
    let mut seen = [false; 3];
    wait_for("the listener hearing all three topics", || {
        robot.send_scan(scan.clone()).unwrap();
        robot.send_odom(odom.clone()).unwrap();
        controller.send(1.25, -0.5).unwrap();
        heard.clear();
        tap.wait(Duration::from_millis(50), &mut heard);
        for h in &heard {
            match h {
                Heard::CmdVel(t) => {
                    assert_eq!((t.linear.x, t.angular.z), (1.25, -0.5));
                    seen[0] = true;
                }
                Heard::Scan(s) => {
                    assert_eq!(s.ranges[..2], scan.ranges[..2]);
                    seen[1] = true;
                }
                Heard::Odom(o) => {
                    assert!((o.pose.pose.orientation.yaw() - 0.75).abs() < 1e-12);
                    seen[2] = true;
                }
            }
        }
        seen.iter().all(|s| *s).then_some(())
    });
    assert_eq!(tap.read_errors(), 0);
}

#[test]
fn another_domain_hears_nothing() {
    let domain = private_domain() + 1;
    let mut params = Ros2Params {
        domain_id: Some(domain),
        ..Ros2Params::default()
    };
    let controller = ControllerLink::connect(&params).unwrap();
    params.domain_id = Some(domain + 1);
    let mut robot = RobotLink::connect(&params, domain + 1, "other_robot").unwrap();
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        controller.send(1.0, 0.0).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        assert!(robot.take_cmd_vel().is_none(), "a twist crossed domains");
    }
}
