//! Integration tests of the generator, in one harness: the human, scenes and rooms, generation
//! into HDF5, and the pinned bytes of every preset.

mod bench_room;
mod furnished;
mod furniture_previews;
mod generate;
mod human;
mod pinned;
mod room;
