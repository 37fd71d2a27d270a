//! Tests of the C ABI, in one binary: [`header`] checks that the checked-in
//! `include/mdwt.h` is what cbindgen generates now and that C and C++ compilers accept
//! it; [`abi`] calls the entry points as a C host would (through the rlib).

mod abi;
mod header;
