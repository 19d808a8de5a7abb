// CSV rows of a chunk of a data frame, the text emato_sumo.core.csvtext writes in Python.
//
// A float64 column is formatted here, each value as Python's float.__repr__ writes it (the
// shortest digits that round-trip, from std::to_chars: libstdc++'s Ryu), NaN as the empty
// field; any other column comes already formatted, its fields each ended by '\n' (the text
// columns csvtext covers hold no line break). csv_rows interleaves them into rows: fields
// joined by ',', each row ended by the given line end.

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <vector>

namespace {

constexpr int FLOAT_COLUMN = 0;  // a column of doubles; any other kind (TEXT_COLUMN = 1): of fields, each ended by '\n'

// Python's repr of x (not NaN) written at out; returns the end (at most 24 characters).
char* float_repr(double x, char* out) {
    if (std::isinf(x)) {
        if (x < 0) *out++ = '-';
        std::memcpy(out, "inf", 3);
        return out + 3;
    }
    char text[32];  // [-]d[.ddd]e(+|-)dd[d]
    const char* end = std::to_chars(text, text + sizeof text, x, std::chars_format::scientific).ptr;
    const char* p = text;
    if (*p == '-') *out++ = *p++;
    char digits[17];
    int n = 0;
    digits[n++] = *p++;
    if (*p == '.')
        for (++p; *p != 'e'; ++p) digits[n++] = *p;
    const bool negative_exponent = p[1] == '-';
    int exponent = 0;
    for (p += 2; p < end; ++p) exponent = 10 * exponent + (*p - '0');
    if (negative_exponent) exponent = -exponent;
    if (exponent < -4 || exponent >= 16) {  // d[.ddd]e-05, 1e+16
        *out++ = digits[0];
        if (n > 1) {
            *out++ = '.';
            std::memcpy(out, digits + 1, n - 1);
            out += n - 1;
        }
        *out++ = 'e';
        *out++ = negative_exponent ? '-' : '+';
        if (negative_exponent) exponent = -exponent;
        if (exponent >= 100) *out++ = static_cast<char>('0' + exponent / 100);
        *out++ = static_cast<char>('0' + exponent / 10 % 10);
        *out++ = static_cast<char>('0' + exponent % 10);
        return out;
    }
    const int point = exponent + 1;  // digits before the decimal point
    if (point <= 0) {  // 0.000ddd
        *out++ = '0';
        *out++ = '.';
        std::memset(out, '0', -point);
        out += -point;
        std::memcpy(out, digits, n);
        return out + n;
    }
    if (point < n) {  // dd.ddd
        std::memcpy(out, digits, point);
        out += point;
        *out++ = '.';
        std::memcpy(out, digits + point, n - point);
        return out + n - point;
    }
    std::memcpy(out, digits, n);  // ddd000.0
    out += n;
    std::memset(out, '0', point - n);
    out += point - n;
    std::memcpy(out, ".0", 2);
    return out + 2;
}

}  // namespace

extern "C" {

// rows rows of columns columns (kinds[c]: FLOAT_COLUMN or TEXT_COLUMN, data[c]: its values) written
// at out, fields joined by ',' and each row ended by the line_end_size bytes of line_end; out
// has room for 25 bytes a float, the text columns' bytes and the line ends. Returns the bytes
// written.
std::size_t csv_rows(std::size_t rows, std::size_t columns, const int* kinds, const void* const* data, const char* line_end,
                     std::size_t line_end_size, char* out) {
    std::vector<const char*> text(columns);  // the next field of each text column
    for (std::size_t c = 0; c < columns; ++c) text[c] = static_cast<const char*>(data[c]);
    char* p = out;
    for (std::size_t r = 0; r < rows; ++r) {
        for (std::size_t c = 0; c < columns; ++c) {
            if (c) *p++ = ',';
            if (kinds[c] == FLOAT_COLUMN) {
                const double x = static_cast<const double*>(data[c])[r];
                if (!std::isnan(x)) p = float_repr(x, p);
            } else {
                const char* field = text[c];
                while (*field != '\n') *p++ = *field++;
                text[c] = field + 1;
            }
        }
        std::memcpy(p, line_end, line_end_size);
        p += line_end_size;
    }
    return static_cast<std::size_t>(p - out);
}

}  // extern "C"
