//! Shards: which records one run makes, and the names of the files a sharded run writes, built and read back here.

use serde::{Deserialize, Serialize};

use super::DatasetError;

const MANIFEST_PREFIX: &str = "manifest-shard-";
const MANIFEST_SUFFIX: &str = ".csv";

/// Which part of the records to make: the records `i` with `i % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "ShardFields")]
pub struct Shard {
    index: u32,
    count: u32,
}

/// The plain fields, checked on the way in.
#[derive(Debug, Deserialize)]
struct ShardFields {
    index: u32,
    count: u32,
}

impl TryFrom<ShardFields> for Shard {
    type Error = DatasetError;
    fn try_from(fields: ShardFields) -> Result<Self, DatasetError> {
        Shard::new(fields.index, fields.count)
    }
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn new(index: u32, count: u32) -> Result<Self, DatasetError> {
        if count == 0 || index >= count {
            return Err(DatasetError::BadShard { text: format!("{index}/{count}") });
        }
        Ok(Self { index, count })
    }

    /// Parse `K/N`.
    pub fn parse(text: &str) -> Result<Self, DatasetError> {
        let bad = || DatasetError::BadShard { text: text.to_string() };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let k: u32 = k.trim().parse().map_err(|_| bad())?;
        let n: u32 = n.trim().parse().map_err(|_| bad())?;
        Self::new(k, n).map_err(|_| bad())
    }

    pub fn index(&self) -> u32 {
        self.index
    }

    pub fn count(&self) -> u32 {
        self.count
    }

    pub fn contains(&self, record: u64) -> bool {
        record % u64::from(self.count) == u64::from(self.index)
    }

    /// `manifest.csv` for the whole set, `manifest-shard-KKKK-of-NNNN.csv` for a shard.
    pub(crate) fn manifest_name(&self) -> String {
        if self.count == 1 {
            "manifest.csv".to_string()
        } else {
            format!("{MANIFEST_PREFIX}{:04}-of-{:04}{MANIFEST_SUFFIX}", self.index, self.count)
        }
    }

    /// `summary.json` for the whole set, `summary-shard-KKKK-of-NNNN.json` for a shard.
    pub(crate) fn summary_name(&self) -> String {
        if self.count == 1 {
            "summary.json".to_string()
        } else {
            format!("summary-shard-{:04}-of-{:04}.json", self.index, self.count)
        }
    }

    /// The shard a file name written by [`Shard::manifest_name`] stands for: `Ok(None)` for a file that is not a
    /// shard manifest, an error for one that looks like it but names no valid shard.
    pub(crate) fn from_manifest_name(name: &str) -> Result<Option<Shard>, DatasetError> {
        let Some(numbers) = name.strip_prefix(MANIFEST_PREFIX).and_then(|n| n.strip_suffix(MANIFEST_SUFFIX)) else {
            return Ok(None);
        };
        let bad = || DatasetError::Merge {
            message: format!(
                "{name}: cannot read the shard number from the file name (expected \
                 {MANIFEST_PREFIX}KKKK-of-NNNN{MANIFEST_SUFFIX} with K < N)"
            ),
        };
        let (index, count) = numbers.split_once("-of-").ok_or_else(bad)?;
        let digits = |text: &str| text.bytes().all(|b| b.is_ascii_digit()).then(|| text.parse::<u32>().ok()).flatten();
        let (Some(index), Some(count)) = (digits(index), digits(count)) else {
            return Err(bad());
        };
        Shard::new(index, count).map(Some).map_err(|_| bad())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_from_k_of_n() {
        assert_eq!(Shard::parse("3/10").unwrap(), Shard::new(3, 10).unwrap());
        assert_eq!(Shard::parse(" 0 / 1 ").unwrap(), Shard::WHOLE);
        for bad in ["", "3", "3/", "/3", "3/3", "4/3", "-1/3", "1/0", "a/b", "1/2/3"] {
            let err = Shard::parse(bad).unwrap_err();
            assert!(matches!(&err, DatasetError::BadShard { text } if text == bad), "{bad}: {err}");
        }
    }

    #[test]
    fn every_record_falls_in_exactly_one_shard() {
        for count in 1..=7u32 {
            let shards: Vec<Shard> = (0..count).map(|k| Shard::new(k, count).unwrap()).collect();
            for record in 0..100u64 {
                assert_eq!(shards.iter().filter(|s| s.contains(record)).count(), 1, "record {record} of {count}");
            }
        }
    }

    #[test]
    fn file_names_read_back_as_the_shard_that_wrote_them() {
        for (index, count) in [(0, 2), (1, 2), (9, 10), (123, 4000), (0, 10_000), (99_998, 99_999)] {
            let shard = Shard::new(index, count).unwrap();
            let name = shard.manifest_name();
            assert_eq!(Shard::from_manifest_name(&name).unwrap(), Some(shard), "{name}");
            assert!(shard.summary_name().starts_with("summary-shard-"));
        }
        assert_eq!(Shard::WHOLE.manifest_name(), "manifest.csv");
        assert_eq!(Shard::WHOLE.summary_name(), "summary.json");
        assert_eq!(Shard::new(2, 3).unwrap().manifest_name(), "manifest-shard-0002-of-0003.csv");
        assert_eq!(Shard::new(2, 3).unwrap().summary_name(), "summary-shard-0002-of-0003.json");
        for other in ["manifest.csv", "spec.toml", "manifest-shard-0001-of-0002.csv.partial", "summary.json"] {
            assert_eq!(Shard::from_manifest_name(other).unwrap(), None, "{other}");
        }
        for bad in ["manifest-shard-0003-of-0003.csv", "manifest-shard-x-of-0003.csv", "manifest-shard-0001.csv"] {
            let err = Shard::from_manifest_name(bad).unwrap_err();
            assert!(err.to_string().contains(bad), "{bad}: {err}");
        }
    }

    #[test]
    fn a_shard_read_from_json_is_checked() {
        let shard: Shard = serde_json::from_str(r#"{"index":1,"count":3}"#).unwrap();
        assert_eq!(shard, Shard::new(1, 3).unwrap());
        assert_eq!(serde_json::to_string(&shard).unwrap(), r#"{"index":1,"count":3}"#);
        assert!(serde_json::from_str::<Shard>(r#"{"index":3,"count":3}"#).is_err());
    }
}
