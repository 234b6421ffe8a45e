toile_add_test(render
  SOURCES
    copy_test.cc
    render_test.cc
    renderer_conformance_test.cc
    web_export_test.cc
  LIBS
    toile::render toile::processing toile::sim
  SERIAL *Faster*
  TIMEOUT 900)
