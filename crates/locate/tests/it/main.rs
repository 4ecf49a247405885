//! Integration tests of `locate`: against images whose digit place and size are known.

mod crop;
mod find;
mod gray;
mod skeleton;
