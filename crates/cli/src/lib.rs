//! What the `pegasus` binary does with clap beyond declaring its flags: errors as one
//! line ([`error_line`]), the value parsers its flags share ([`one_of`],
//! [`positive_count`]), and `train --config FILE` ([`expand`], [`resolved`]). `bin/`
//! declares the flags and dispatches; this crate holds the logic, so it can be read and
//! tested apart from the declarations.

#![deny(missing_docs)]

mod error_line;
mod parsers;
mod train_config;

pub use error_line::error_line;
pub use parsers::{one_of, positive_count};
pub use train_config::{expand, resolved};
