//! `same schema [--kind K] [--example]`: the JSON Schemas of the messages.

use std::process::ExitCode;

use same_schemas::{MessageKind, examples, schema};

/// Options of `same schema`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Only this kind (`complaint`, `target`, ..., `error`).
    #[arg(long)]
    pub kind: Option<MessageKind>,
    /// Print a valid example message of the kind instead of its schema (synthetic).
    #[arg(long, requires = "kind")]
    pub example: bool,
}

pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match (args.kind, args.example) {
        (Some(kind), true) => {
            let message = examples::example(kind, &examples::route());
            println!("{}", serde_json::to_string_pretty(&message)?);
        }
        (Some(kind), false) => print!("{}", schema::json_schema_text(kind)),
        (None, _) => {
            let all: serde_json::Map<String, serde_json::Value> = MessageKind::ALL
                .iter()
                .map(|&k| {
                    (
                        k.as_str().to_owned(),
                        serde_json::to_value(same_schemas::AnyMessage::json_schema(k)),
                    )
                })
                .map(|(k, v)| v.map(|v| (k, v)))
                .collect::<Result<_, _>>()?;
            println!("{}", serde_json::to_string_pretty(&all)?);
        }
    }
    Ok(ExitCode::SUCCESS)
}
