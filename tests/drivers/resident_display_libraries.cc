// Under LeakSanitizer, the libraries that GLFW and Mesa load for the display projector's window
// are kept loaded until the process ends. GLFW and Mesa unload them when the window closes;
// blocks that their globals still held then look leaked, from a module no longer mapped, so
// that no suppression can name them. Loaded first with RTLD_NODELETE, they stay mapped, their
// globals stay roots, and a real leak of Toile's stays visible.
#include <dlfcn.h>
#include <gtest/gtest.h>

namespace {

class ResidentDisplayLibraries : public ::testing::Environment {
 public:
  void SetUp() override {
    // The libraries GLFW opens itself (dlopen) and those Mesa's GLX opens for llvmpipe.
    for (const char* name :
         {"libGL.so.1", "libGLX_mesa.so.0", "/usr/lib/x86_64-linux-gnu/dri/swrast_dri.so",
          "libXrandr.so.2", "libXi.so.6", "libXcursor.so.1", "libXinerama.so.1", "libXrender.so.1",
          "libXxf86vm.so.1", "libX11-xcb.so.1"})
      dlopen(name, RTLD_NOW | RTLD_NODELETE);  // a library that is missing is not used either
  }
};

#ifdef TOILE_SANITIZED
const auto* const kResident = ::testing::AddGlobalTestEnvironment(new ResidentDisplayLibraries);
#endif

}  // namespace
