# The drilling simulation step (FSM + fixtures + feed + erosion + contact +
# watchdog), the scenario format and the headless procedure runner.
add_library(kwsim_sim STATIC scenario.cc default_scenario.cc sim.cc procedure.cc bone_collider.cc)
target_include_directories(kwsim_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kwsim_sim PUBLIC kwsim_physics kwsim_device kwsim_volume kwsim_mesh kwsim_contact kwsim_config
                      PRIVATE kwsim_warnings)
