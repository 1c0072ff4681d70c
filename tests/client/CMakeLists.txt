# Tests of the client library and the clients, against the real kwsim-server.
add_subdirectory(core)
add_subdirectory(observe)
add_subdirectory(xray)
