# Tests of the client library and the clients, against the real kwsim-server.
foreach(dir core observe xray gl display gui desk mcap record replay report tracker)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
