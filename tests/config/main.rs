//! The configuration and the command line: bad values named with their key
//! and file, the generated reference, moved keys, live reload, camera choice.
//! (One test binary for all of them: each binary links the whole app.)

mod bad_input;
mod bad_sizes_are_refused;
mod camera_choice;
mod config_reference;
mod conflicting_flags_are_refused;
mod old_sph_keys_name_their_new_place;
mod reload;
mod reload_keeps_b_and_m;
mod set_wrong_kind_in_tagged_table;
