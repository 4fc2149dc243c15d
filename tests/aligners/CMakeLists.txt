reglab_add_test_suite(aligners_tests test_ransac.cpp test_fgr.cpp test_gnc_tls.cpp)
