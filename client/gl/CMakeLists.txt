# kwsim_client_gl: what every GL client shares — a GLFW window with an
# OpenGL 3.3 core context (visible on a chosen monitor, or hidden for
# headless runs under Xvfb + Mesa), offscreen framebuffers, pixel read-back
# to PNG, shader compilation; kwsim_imgui: Debian's Dear ImGui with its GLFW
# and OpenGL 3 backends.
find_package(OpenGL REQUIRED)
find_package(glfw3 3.3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_library(kwsim_client_gl STATIC window.cc)
target_include_directories(kwsim_client_gl PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(kwsim_client_gl SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(kwsim_client_gl PUBLIC glfw OpenGL::GL opencv_core opencv_imgproc opencv_imgcodecs
                      PRIVATE kwsim_warnings)

find_path(IMGUI_INCLUDE_DIR imgui.h PATH_SUFFIXES imgui REQUIRED)
find_library(IMGUI_LIBRARY NAMES imgui REQUIRED)
# Debian's imgui is built against the system stb (libstb, its font rasteriser
# and rect packer): stb must follow imgui on the link line (--as-needed).
find_library(STB_LIBRARY NAMES stb REQUIRED)
add_library(kwsim_imgui INTERFACE)
target_include_directories(kwsim_imgui SYSTEM INTERFACE ${IMGUI_INCLUDE_DIR} ${IMGUI_INCLUDE_DIR}/backends)
target_link_libraries(kwsim_imgui INTERFACE ${IMGUI_LIBRARY} ${STB_LIBRARY} kwsim_client_gl ${CMAKE_DL_LIBS})
