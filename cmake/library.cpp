// libwaymark: every module of Waymark in one shared library (cmake/install.cmake). The
// code lives in the modules' static libraries, linked in whole; this file only gives the
// library a version symbol of its own.
extern "C" const char* waymark_library_version() { return "0.1.0"; }
