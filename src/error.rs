//! Errors, split by who must act: bad input (exit 2) or a fault of the tool (exit 1).

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The user's input is wrong: names the source (file or option), the field and what was
    /// expected.
    #[error("{source_name}: {field}: {message}")]
    BadInput {
        source_name: String,
        field: String,
        message: String,
    },
    #[error("{path}: {err}")]
    Io {
        path: String,
        #[source]
        err: std::io::Error,
    },
    #[error("internal error: {0}")]
    Internal(String),
}

impl Error {
    pub fn bad(
        source_name: impl Into<String>,
        field: impl Into<String>,
        msg: impl Into<String>,
    ) -> Self {
        Error::BadInput {
            source_name: source_name.into(),
            field: field.into(),
            message: msg.into(),
        }
    }

    pub fn io(path: &Path, err: std::io::Error) -> Self {
        Error::Io {
            path: path.display().to_string(),
            err,
        }
    }

    /// Process exit status: 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::BadInput { .. } => 2,
            _ => 1,
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// Parses JSON into `T`, naming the offending field's path on failure.
pub fn parse_json<T: serde::de::DeserializeOwned>(source_name: &str, text: &str) -> Result<T> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." {
            "(document)".to_string()
        } else {
            path
        };
        Error::bad(source_name, field, e.into_inner().to_string())
    })
}
