# common/: pure building blocks shared by the server and every client.
# math and volume depend on nothing of ours; dds and validate sit on idl/.
foreach(component math rt config volume mesh dds validate io)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt AND NOT "common/${component}" IN_LIST KWSIM_SKIP)
    add_subdirectory(${component})
  endif()
endforeach()
