// Under ThreadSanitizer only: TBB runs every parallel loop on the thread that calls it.
// ThreadSanitizer cannot see the synchronisation inside Debian's prebuilt TBB scheduler (or
// inside Embree's use of it), so every parallel_for body was reported racing with its caller:
// hundreds of reports that hid the ones about Toile's own threads. With one thread a loop, what
// it reports is the daemon's, the drivers' and the scan's threads. Other builds are untouched.
#if defined(__SANITIZE_THREAD__)
#include <oneapi/tbb/global_control.h>

namespace toile {
namespace {

const tbb::global_control kOneThreadALoop(tbb::global_control::max_allowed_parallelism, 1);

}  // namespace
}  // namespace toile
#endif
