# kwsim-report: the analysis on scripted sessions, the plots and the HTML,
# and the program live against a real kwsim-server.
kwsim_add_test(test_report_analyzer SOURCES analyzer_test.cc LIBS kwsim_report_analysis)
kwsim_add_test(test_report_output SOURCES output_test.cc LIBS kwsim_report_output)
kwsim_add_test(test_report_live SOURCES live_test.cc LIBS kwsim_sim kwsim_dds kwsim_test_support TIMEOUT 240 SERIAL)
add_dependencies(test_report_live kwsim-server kwsim-report)
kwsim_add_test(test_report_e2e SOURCES report_e2e_test.cc LIBS kwsim_sim kwsim_mcap kwsim_dds kwsim_test_support TIMEOUT 300 SERIAL)
add_dependencies(test_report_e2e kwsim-server kwsim-record kwsim-report)
