// Declares a drivers function by hand (no header) and calls it: links only where the
// library that calls it links toile::drivers.
namespace toile::drivers {
enum class PixelFormat;
int BitDepth(PixelFormat format);
}  // namespace toile::drivers

int ProbeCallsDrivers() {
  return toile::drivers::BitDepth(static_cast<toile::drivers::PixelFormat>(1));
}
