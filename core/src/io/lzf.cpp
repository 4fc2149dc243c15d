// LZF decompression (Marc Lehmann's liblzf format, which PCL uses for
// binary_compressed PCD). The stream is a sequence of runs, each opened by a
// control byte c:
//   c < 32:  a literal run of c + 1 bytes, copied from the input;
//   c >= 32: a back reference: length (c >> 5) + 2, with 7 meaning 7 + the next
//            byte; offset ((c & 31) << 8) + the next byte + 1 back from the
//            output position; the copy may overlap what it writes.
// Every read and write is bounds-checked: corrupt data gives 0, never a read or
// write outside the buffers.
#include <cstring>

#include "formats.hpp"

namespace reglab::io {

size_t lzf_decompress(const std::uint8_t* in, size_t in_size, std::uint8_t* out, size_t out_size) {
  size_t ip = 0, op = 0;
  while (ip < in_size) {
    const unsigned c = in[ip++];
    if (c < 32) {
      const size_t n = c + 1;
      if (ip + n > in_size || op + n > out_size) return 0;
      std::memcpy(out + op, in + ip, n);
      ip += n, op += n;
      continue;
    }
    size_t n = c >> 5;
    if (n == 7) {
      if (ip >= in_size) return 0;
      n += in[ip++];
    }
    n += 2;
    if (ip >= in_size) return 0;
    const size_t back = ((c & 31u) << 8) + in[ip++] + 1;
    if (back > op || op + n > out_size) return 0;
    if (back >= n) {
      std::memcpy(out + op, out + op - back, n);  // no overlap
      op += n;
    } else {
      for (size_t i = 0; i < n; ++i, ++op) out[op] = out[op - back];  // a repeating pattern
    }
  }
  return op;
}

}  // namespace reglab::io
