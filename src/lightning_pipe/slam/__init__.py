"""SLAM backends: ORB-SLAM3 (pyorbslam3) in a child process, or an external engine."""
