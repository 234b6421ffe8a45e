# The hybrid renderer (issue 8): the CPU reference (Embree for the mesh) and OpenGL 4.5 through
# EGL; reads the digital copy (processing/copy); exports it for the web (IIIF, OpenLIME).
toile_add_library(render
  SOURCES
    src/cpu_renderer.cc
    src/egl_context.cc
    src/gl_renderer.cc
    src/render_common.cc
    src/viewer.cc
    src/web_export.cc
  PUBLIC_LIBS
    toile::core toile::processing
  PRIVATE_LIBS
    embree TBB::tbb OpenGL::OpenGL OpenGL::EGL X11::X11 JPEG::JPEG)
