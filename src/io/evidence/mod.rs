//! Evidence: what a run read and wrote and who vouches for it: `manifest.json` with its
//! digests ([`manifest`]), the command line, time and input hashes ([`provenance`]),
//! the Ed25519 signature and its check ([`signing`]), a folder as a BagIt bag
//! ([`bagit`]) and the report printed to PDF ([`pdf`]); a run's outputs staged, listed
//! and committed together ([`bundle`]), and who signs them with which key ([`signer`]).

pub mod bagit;
pub mod bundle;
pub mod manifest;
pub mod pdf;
pub mod provenance;
pub mod signer;
pub mod signing;
