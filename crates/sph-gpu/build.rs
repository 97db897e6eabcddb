// The workspace's probe for the tests that need a graphics driver (see the
// file itself): the GPU solver's tests are ignored where there is none.
include!("../../build.rs");
