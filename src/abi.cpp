// The public classes' layouts as compiled into liborient (include/orient/abi.hpp).
#include "orient/abi.hpp"

namespace orient {

AbiLayout abiLayoutOfLibrary() noexcept { return abiLayoutHere(); }

}  // namespace orient
