//! `rise-pso config`: the paper's defaults as commented TOML.

use clap::Args;

use crate::config::Config;
use crate::error::{Error, Result};
use crate::report::print_stdout;

/// The flags of `rise-pso config`.
#[derive(Args, Debug)]
pub struct ConfigArgs {
    /// Print the paper's defaults as TOML.
    #[arg(long)]
    print_default: bool,
}

/// Prints [`Config::default`](crate::config::Config::default) as commented TOML; without
/// `--print-default` there is nothing to do, which is an input error.
pub fn exec(a: ConfigArgs) -> Result<()> {
    if !a.print_default {
        return Err(Error::input(
            "nothing to do: use `rise-pso config --print-default`",
        ));
    }
    let text = Config::default()
        .to_commented_toml()
        .map_err(|e| Error::config(format!("cannot serialize defaults: {e}")))?;
    print_stdout(&text)
}
