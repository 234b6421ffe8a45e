// Compiles only where toile::drivers is a declared dependency.
#include "toile/drivers/camera.h"

int main() { return toile::drivers::BitDepth(toile::drivers::PixelFormat::kMono12) == 12 ? 0 : 1; }
