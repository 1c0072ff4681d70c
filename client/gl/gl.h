// OpenGL 3.3 core entry points for the GL clients (display, gui, desk
// device). Linux's libGL (glvnd) exports every core function, so the
// prototypes of glcorearb.h link directly: no loader library.
#pragma once

#ifndef GL_GLEXT_PROTOTYPES
#define GL_GLEXT_PROTOTYPES 1
#endif
#include <GL/glcorearb.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
