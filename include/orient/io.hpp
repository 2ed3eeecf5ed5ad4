// orient — the whole input/output layer in one include: units (units.hpp), samples and the merge of
// per-sensor streams (sample.hpp), the delimited-text tokenizer (csv_tokenizer.hpp), the IMU CSV
// reader (csv.hpp), orientation CSV files (orientation_io.hpp), the BROAD trial reader (broad.hpp)
// and the estimate writers (writers.hpp). The errors they throw, with their exit codes, are in
// errors.hpp. Include the one header a file needs; this one is for code that uses several.
#pragma once

#include "orient/broad.hpp"
#include "orient/csv.hpp"
#include "orient/csv_tokenizer.hpp"
#include "orient/errors.hpp"
#include "orient/orientation_io.hpp"
#include "orient/sample.hpp"
#include "orient/units.hpp"
#include "orient/writers.hpp"
