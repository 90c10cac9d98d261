//! Pose estimation: wheel odometry with IMU yaw rate (v1); slip model and EKF later (4.1).
