//! The instruction tokenizer: a closed, word-level vocabulary built from the training
//! instructions and stored as a Hugging Face `tokenizer.json`, run through the `tokenizers` crate.
//!
//! `hamlet-tiny` has no pretrained language model, so a subword vocabulary would only spend
//! embedding rows on words no task uses; a word-level vocabulary keeps `vocab_size` small (64 in
//! the tiny config). The vocabulary is closed: an unknown word is an error naming the word rather
//! than a silent `[UNK]`, because an embedding the model never trained on would steer the policy
//! without anyone noticing. A real GR00T checkpoint ships its own `tokenizer.json`; it loads
//! through [`InstructionTokenizer::from_file`] the same way.

use std::collections::BTreeSet;
use std::path::Path;

use tokenizers::models::wordlevel::WordLevel;
use tokenizers::normalizers::Lowercase;
use tokenizers::pre_tokenizers::bert::BertPreTokenizer;
use tokenizers::{
    NormalizedString, Normalizer, OffsetReferential, OffsetType, PreTokenizedString, PreTokenizer,
    Tokenizer,
};

/// Id 0: padding, so a zero-filled id tensor is all padding.
pub const PAD_TOKEN: &str = "[PAD]";
/// Id 1: what the word-level model returns for a word outside the vocabulary (then rejected).
pub const UNK_TOKEN: &str = "[UNK]";

#[derive(Debug, thiserror::Error)]
pub enum TokenizerError {
    #[error("instruction is empty: expected at least one word")]
    EmptyInstruction,
    #[error(
        "instruction contains {} word(s) outside the tokenizer's closed vocabulary of {vocab_size} tokens: {}",
        words.len(),
        words.iter().map(|w| format!("{w:?}")).collect::<Vec<_>>().join(", ")
    )]
    UnknownWords {
        words: Vec<String>,
        vocab_size: usize,
    },
    #[error("cannot build a vocabulary: the instructions contain no words")]
    NoWords,
    #[error("cannot read tokenizer file {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("invalid tokenizer.json: {0}")]
    Parse(String),
    #[error("tokenizer failed on {text:?}: {message}")]
    Encode { text: String, message: String },
    #[error("cannot serialize the tokenizer: {0}")]
    Serialize(String),
}

/// Turns instructions into token ids for the backbone's `embed_tokens`.
#[derive(Debug, Clone)]
pub struct InstructionTokenizer {
    inner: Tokenizer,
    /// Id of `[UNK]` if the vocabulary has one; any id equal to it marks an unknown word.
    unk_id: Option<u32>,
}

impl InstructionTokenizer {
    /// Builds the closed vocabulary `[PAD]`=0, `[UNK]`=1, then every word of `instructions`
    /// (lowercased, split on whitespace and punctuation, each punctuation mark its own word) in
    /// sorted order, so the same instruction set always yields the same ids.
    pub fn build_word_level(instructions: &[&str]) -> Result<Self, TokenizerError> {
        let mut words = BTreeSet::new();
        for text in instructions {
            for word in split_words(text)? {
                words.insert(word);
            }
        }
        if words.is_empty() {
            return Err(TokenizerError::NoWords);
        }
        let vocab = [PAD_TOKEN.to_string(), UNK_TOKEN.to_string()]
            .into_iter()
            .chain(words)
            .enumerate()
            .map(|(i, w)| (w, i as u32))
            .collect();
        let model = WordLevel::builder()
            .vocab(vocab)
            .unk_token(UNK_TOKEN.to_string())
            .build()
            .map_err(|e| TokenizerError::Parse(e.to_string()))?;
        let mut inner = Tokenizer::new(model);
        inner.with_normalizer(Some(Lowercase));
        inner.with_pre_tokenizer(Some(BertPreTokenizer));
        Ok(Self::wrap(inner))
    }

    /// Parses a Hugging Face `tokenizer.json`.
    pub fn from_json_bytes(bytes: &[u8]) -> Result<Self, TokenizerError> {
        let inner =
            Tokenizer::from_bytes(bytes).map_err(|e| TokenizerError::Parse(e.to_string()))?;
        Ok(Self::wrap(inner))
    }

    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, TokenizerError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|cause| TokenizerError::Io {
            path: path.display().to_string(),
            cause,
        })?;
        Self::from_json_bytes(&bytes)
    }

    /// The `tokenizer.json` text (pretty-printed, Hugging Face format).
    pub fn to_json_string(&self) -> Result<String, TokenizerError> {
        self.inner
            .to_string(true)
            .map_err(|e| TokenizerError::Serialize(e.to_string()))
    }

    /// Tokens in the vocabulary, `[PAD]` and `[UNK]` included; must not exceed
    /// `language.vocab_size` of the model it feeds.
    pub fn vocab_size(&self) -> usize {
        self.inner.get_vocab_size(true)
    }

    pub fn token_to_id(&self, token: &str) -> Option<u32> {
        self.inner.token_to_id(token)
    }

    /// The padding id (`[PAD]`), 0 for vocabularies built here.
    pub fn pad_id(&self) -> Option<u32> {
        self.inner.token_to_id(PAD_TOKEN)
    }

    /// Token ids of an instruction; an empty instruction or an unknown word is an error.
    pub fn encode(&self, text: &str) -> Result<Vec<u32>, TokenizerError> {
        if text.trim().is_empty() {
            return Err(TokenizerError::EmptyInstruction);
        }
        let encoding = self
            .inner
            .encode(text, false)
            .map_err(|e| TokenizerError::Encode {
                text: text.to_string(),
                message: e.to_string(),
            })?;
        let ids = encoding.get_ids();
        if ids.is_empty() {
            return Err(TokenizerError::EmptyInstruction);
        }
        if let Some(unk) = self.unk_id {
            let mut unknown: Vec<String> = Vec::new();
            for (id, &(start, end)) in ids.iter().zip(encoding.get_offsets()) {
                if *id == unk {
                    // Offsets are byte offsets into `text`; `get` keeps a surprising offset from panicking.
                    let word = text.get(start..end).unwrap_or(UNK_TOKEN).to_string();
                    if !unknown.contains(&word) {
                        unknown.push(word);
                    }
                }
            }
            if !unknown.is_empty() {
                return Err(TokenizerError::UnknownWords {
                    words: unknown,
                    vocab_size: self.vocab_size(),
                });
            }
        }
        Ok(ids.to_vec())
    }

    fn wrap(inner: Tokenizer) -> Self {
        let unk_id = inner.token_to_id(UNK_TOKEN);
        InstructionTokenizer { inner, unk_id }
    }
}

/// The words of `text` exactly as the built tokenizer sees them: [`Lowercase`], then
/// [`BertPreTokenizer`] (split on whitespace, isolate each punctuation character).
fn split_words(text: &str) -> Result<Vec<String>, TokenizerError> {
    let fail = |e: tokenizers::Error| TokenizerError::Encode {
        text: text.to_string(),
        message: e.to_string(),
    };
    let mut normalized = NormalizedString::from(text);
    Lowercase.normalize(&mut normalized).map_err(fail)?;
    let mut pretokenized = PreTokenizedString::from(normalized);
    BertPreTokenizer
        .pre_tokenize(&mut pretokenized)
        .map_err(fail)?;
    Ok(pretokenized
        .get_splits(OffsetReferential::Normalized, OffsetType::Byte)
        .into_iter()
        .map(|(word, _, _)| word.to_string())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const INSTRUCTIONS: [&str; 3] = [
        "Pick up the red cube and place it in the bowl.",
        "Pick the cube twice",
        "cover the cube, then stack",
    ];

    #[test]
    fn vocabulary_is_pad_unk_then_sorted_words() -> Result<(), TokenizerError> {
        let tok = InstructionTokenizer::build_word_level(&INSTRUCTIONS)?;
        assert_eq!(tok.token_to_id("[PAD]"), Some(0));
        assert_eq!(tok.token_to_id("[UNK]"), Some(1));
        // Sorted: "," < "." < "and" < "bowl" < …
        assert_eq!(tok.token_to_id(","), Some(2));
        assert_eq!(tok.token_to_id("."), Some(3));
        assert_eq!(tok.token_to_id("and"), Some(4));
        assert_eq!(tok.vocab_size(), 2 + 16);
        let ids = tok.encode("PICK the Cube.")?;
        let expected: Vec<u32> = ["pick", "the", "cube", "."]
            .iter()
            .filter_map(|w| tok.token_to_id(w))
            .collect();
        assert_eq!(ids, expected);
        Ok(())
    }

    #[test]
    fn round_trips_through_json() -> Result<(), TokenizerError> {
        let tok = InstructionTokenizer::build_word_level(&INSTRUCTIONS)?;
        let json = tok.to_json_string()?;
        assert!(json.contains("\"WordLevel\"") && json.contains("\"[UNK]\""));
        let back = InstructionTokenizer::from_json_bytes(json.as_bytes())?;
        assert_eq!(back.vocab_size(), tok.vocab_size());
        for text in INSTRUCTIONS {
            assert_eq!(back.encode(text)?, tok.encode(text)?);
        }
        let dir = tempfile::tempdir().map_err(|cause| TokenizerError::Io {
            path: "tempdir".into(),
            cause,
        })?;
        let path = dir.path().join("tokenizer.json");
        std::fs::write(&path, &json).map_err(|cause| TokenizerError::Io {
            path: "write".into(),
            cause,
        })?;
        assert_eq!(
            InstructionTokenizer::from_file(&path)?.encode("stack")?,
            tok.encode("stack")?
        );
        Ok(())
    }

    #[test]
    fn unknown_words_are_named_and_the_vocabulary_is_called_closed() -> Result<(), TokenizerError> {
        let tok = InstructionTokenizer::build_word_level(&INSTRUCTIONS)?;
        let err = tok
            .encode("pick the Green cube and the green bowl!")
            .unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("\"Green\"") && msg.contains("\"!\"") && msg.contains("closed vocabulary"),
            "{msg}"
        );
        match err {
            TokenizerError::UnknownWords { words, .. } => {
                assert_eq!(words, ["Green", "green", "!"])
            }
            other => panic!("unexpected error {other}"),
        }
        Ok(())
    }

    #[test]
    fn empty_instructions_and_files_are_errors() -> Result<(), TokenizerError> {
        let tok = InstructionTokenizer::build_word_level(&INSTRUCTIONS)?;
        assert!(matches!(
            tok.encode(""),
            Err(TokenizerError::EmptyInstruction)
        ));
        assert!(matches!(
            tok.encode(" \t\n"),
            Err(TokenizerError::EmptyInstruction)
        ));
        assert!(matches!(
            InstructionTokenizer::build_word_level(&["  "]),
            Err(TokenizerError::NoWords)
        ));
        assert!(matches!(
            InstructionTokenizer::from_json_bytes(b"{not json"),
            Err(TokenizerError::Parse(_))
        ));
        let err = InstructionTokenizer::from_file("/nonexistent/tokenizer.json")
            .unwrap_err()
            .to_string();
        assert!(err.contains("/nonexistent/tokenizer.json"), "{err}");
        Ok(())
    }
}
