reglab_add_test_suite(cli_tests test_cli.cpp)
