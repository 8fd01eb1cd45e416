#pragma once
// Compact columns, for carrying feature files to another machine (`waymark dataset pack`,
// scripts/train-device.sh). A [rows, cols] float matrix is quantized per column to 16 bits over
// the column's range, differenced down each column (mod 2^16) and stored as two byte planes,
// column after column: motion at 30 fps changes little from one frame to the next, so the
// planes compress well (xz: SAMP's poses 75 MB → 19 MB, against 26 MB as F16). Each value comes
// back within half a quantization step, (max − min) / 131070 of its column.
//
// In a safetensors file the matrix NAME becomes NAME.packed (U8 [2, cols, rows]: low bytes,
// then high bytes), NAME.lo and NAME.step (F32 [cols]); value = lo + q · step; NAME.shape (I64)
// holds the shape of a tensor of other than two dimensions.
#include <string>
#include <vector>

#include "core/safetensors.h"

namespace waymark {

// Adds NAME.packed, NAME.lo and NAME.step for the [rows, cols] matrix `values` (row-major).
void put_packed_columns(SafetensorsFile& f, const std::string& name, const std::vector<float>& values,
                        std::int64_t rows, std::int64_t cols);
// Any tensor of one or more dimensions: its last dimension is the columns, the others the
// rows; NAME.shape (I64) keeps its shape.
void put_packed_tensor(SafetensorsFile& f, const std::string& name, const Tensor& t);

bool has_packed_columns(const SafetensorsFile& f, const std::string& name);

// The matrix back, row-major; rows and cols from the stored shapes. Errors name `source`
// and the tensor when the three tensors do not fit together.
std::vector<float> read_packed_columns(const SafetensorsFile& f, const std::string& name, const std::string& source,
                                       std::int64_t& rows, std::int64_t& cols);
// As an F32 tensor of its original shape (NAME.shape; [rows, cols] without it).
Tensor read_packed_tensor(const SafetensorsFile& f, const std::string& name, const std::string& source);

}  // namespace waymark
