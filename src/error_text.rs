//! One line for an error and its causes, as the CLI, the binary and job records print them.
//!
//! Most module errors put their source's text in their own message (so that a `to_string()` in an HTTP answer
//! says everything) and also expose it as `source()` (so that callers can walk the chain). Printing the chain as
//! well, as `anyhow`'s `{:#}` does, would say each cause twice ("cannot read: No such file or directory (os error
//! 2): No such file or directory (os error 2)"); [`one_line`] adds a cause only when the text so far does not
//! already contain it.

use std::error::Error;

/// The error's message, then `": cause"` for each cause in its chain that the text so far does not contain.
pub fn one_line(error: &(dyn Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(current) = cause {
        let said = current.to_string();
        if !said.is_empty() && !text.contains(&said) {
            text.push_str(": ");
            text.push_str(&said);
        }
        cause = current.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    enum Inner {
        #[error("the disk is full")]
        Full,
    }

    #[derive(Debug, thiserror::Error)]
    enum Outer {
        /// Says its source itself.
        #[error("writing x.npy: {source}")]
        Saying {
            #[source]
            source: Inner,
        },
        /// Leaves its source to the chain.
        #[error("writing y.npy")]
        Leaving {
            #[source]
            source: Inner,
        },
    }

    #[test]
    fn a_cause_is_said_once_whether_or_not_the_message_says_it() {
        assert_eq!(one_line(&Outer::Saying { source: Inner::Full }), "writing x.npy: the disk is full");
        assert_eq!(one_line(&Outer::Leaving { source: Inner::Full }), "writing y.npy: the disk is full");
        let wrapped = anyhow::Error::new(Outer::Saying { source: Inner::Full }).context("job 7");
        assert_eq!(one_line(wrapped.as_ref()), "job 7: writing x.npy: the disk is full");
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory (os error 2)");
        let read = crate::formats::FormatError::Io { file: "a.npy".into(), source: io };
        assert_eq!(one_line(&read), "a.npy: cannot read: No such file or directory (os error 2)");
    }
}
