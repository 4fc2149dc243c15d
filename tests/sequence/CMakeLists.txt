reglab_add_test_suite(sequence_tests test_trajectory_metrics.cpp test_pose_graph.cpp test_sequence.cpp test_trajectory_io.cpp
                      test_motion_prior.cpp test_sequence_parts.cpp test_feed_odometry.cpp test_up_axis.cpp)
