//! Object tokens of an instruction (supplementary 2.2, Table 5): the mpcat40 categories it
//! mentions, in order. The paper parses with a VQA model; we match phrases instead, which
//! needs no model and is reproducible: the longest phrase of the category mapping's raw
//! names (synonyms included, `"bedside table"` -> chest_of_drawers) wins, plurals are folded,
//! room names ("dining room", "kitchen") are consumed without a token, and a short list of
//! words that the mapping lists as objects but instructions use otherwise ("top", "front",
//! "left") is ignored when it stands alone.

use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};

/// Rooms and areas: they have no mpcat40 class, and consuming them keeps their words
/// ("dining" in "dining room") from matching objects.
pub const ROOM_WORDS: &[&str] = &[
    "kitchen",
    "bedroom",
    "bathroom",
    "restroom",
    "living room",
    "dining room",
    "family room",
    "tv room",
    "laundry room",
    "game room",
    "media room",
    "sitting room",
    "rest room",
    "powder room",
    "utility room",
    "hallway",
    "hall",
    "corridor",
    "office",
    "study",
    "den",
    "library",
    "lobby",
    "foyer",
    "entryway",
    "porch",
    "patio",
    "balcony",
    "terrace",
    "deck",
    "garage",
    "pantry",
    "lounge",
    "gym",
    "spa",
    "yard",
    "garden",
    "courtyard",
    "pool",
    "room",
    "area",
    "loft",
    "attic",
    "basement",
    "nursery",
    "closet room",
    "washroom",
];

/// Rooms read as the object that most signals them (`sos.room_objects`, issue 16 variant a):
/// the paper's parser drops room words, yet R2R instructions name rooms about as often as
/// objects ("walk into the bathroom"). Rooms without one telling object (hallway, office) stay
/// without a token.
pub const ROOM_OBJECTS: &[(&str, &str)] = &[
    ("kitchen", "counter"),
    ("pantry", "shelving"),
    ("bathroom", "toilet"),
    ("restroom", "toilet"),
    ("rest room", "toilet"),
    ("powder room", "toilet"),
    ("washroom", "toilet"),
    ("bedroom", "bed"),
    ("nursery", "bed"),
    ("living room", "sofa"),
    ("family room", "sofa"),
    ("sitting room", "sofa"),
    ("tv room", "tv_monitor"),
    ("media room", "tv_monitor"),
    ("lounge", "sofa"),
    ("den", "sofa"),
    ("dining room", "table"),
    ("laundry room", "appliances"),
    ("gym", "gym_equipment"),
    ("library", "shelving"),
    ("balcony", "railing"),
    ("porch", "railing"),
    ("deck", "railing"),
];

/// Words the category mapping knows as objects but instructions mostly use as directions,
/// numbers or materials; ignored when they stand alone ("glass door" still matches).
pub const NOT_OBJECTS: &[&str] = &[
    "top", "behind", "front", "side", "end", "back", "middle", "left", "right", "way", "edge",
    "base", "case", "can", "cross", "entrance", "entry", "one", "two", "three", "four", "wood",
    "glass", "stone", "tile", "frame", "sign", "inside", "outside", "open", "level", "bottom",
];

/// Token order (supplementary 2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TokenOrder {
    /// Order of appearance (R2R, REVERIE).
    #[default]
    Appearance,
    /// Sentences in reverse order, tokens in order inside each (SOON, whose instructions go
    /// from the target object outwards to its surroundings).
    ReversedSentences,
}

/// One object mention.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ObjectToken {
    /// mpcat40 index 1..=40.
    pub category: u8,
    /// The words that matched, as written in the mapping (singular).
    pub phrase: String,
    /// Index of the first matched word in the instruction.
    pub word: usize,
}

/// Phrase -> mpcat40 vocabulary.
#[derive(Debug, Clone, Default)]
pub struct ObjectVocab {
    phrases: HashMap<String, u8>,
    rooms: HashSet<String>,
    not_objects: HashSet<String>,
    /// Room -> mpcat40 index, when rooms are read as objects ([`ROOM_OBJECTS`]).
    room_objects: HashMap<String, u8>,
    max_words: usize,
}

fn words(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_alphabetic() && c != '\'')
        .map(|w| w.trim_matches('\'').to_lowercase())
        .filter(|w| !w.is_empty())
        .collect()
}

/// Singular candidates of a word, the word itself first.
fn singulars(w: &str) -> Vec<String> {
    let mut v = vec![w.to_string()];
    if let Some(s) = w.strip_suffix("ies") {
        v.push(format!("{s}y"));
    }
    if let Some(s) = w.strip_suffix("ves") {
        v.push(format!("{s}f"));
        v.push(format!("{s}fe"));
    }
    if let Some(s) = w.strip_suffix("es") {
        v.push(s.to_string());
    }
    if let Some(s) = w.strip_suffix('s').filter(|s| !s.ends_with('s')) {
        v.push(s.to_string());
    }
    v
}

impl ObjectVocab {
    /// From (raw name, mpcat40 index) pairs, e.g. every row of `category_mapping.tsv` plus the
    /// 40 class names. Names are matched lower-case with `#` and `_` read as spaces; pairs
    /// mapped to 0 (void) or above 40 are dropped.
    pub fn new<'a>(pairs: impl IntoIterator<Item = (&'a str, u8)>) -> Self {
        let mut phrases = HashMap::new();
        for (name, k) in pairs {
            if k == 0 || k > 40 {
                continue;
            }
            let key = words(&name.replace(['#', '_'], " ")).join(" ");
            if !key.is_empty() {
                phrases.entry(key).or_insert(k);
            }
        }
        let max_words = phrases
            .keys()
            .map(|p| p.split(' ').count())
            .chain(ROOM_WORDS.iter().map(|p| p.split(' ').count()))
            .max()
            .unwrap_or(1);
        ObjectVocab {
            phrases,
            rooms: ROOM_WORDS.iter().map(|s| s.to_string()).collect(),
            not_objects: NOT_OBJECTS.iter().map(|s| s.to_string()).collect(),
            room_objects: HashMap::new(),
            max_words,
        }
    }

    /// The same vocabulary, reading rooms as the objects that signal them ([`ROOM_OBJECTS`],
    /// `category` maps the object names to mpcat40 indices).
    pub fn with_room_objects(mut self, category: impl Fn(&str) -> Option<u8>) -> Self {
        self.room_objects = ROOM_OBJECTS
            .iter()
            .filter_map(|&(room, object)| Some((room.to_string(), category(object)?)))
            .collect();
        self
    }

    pub fn len(&self) -> usize {
        self.phrases.len()
    }

    pub fn is_empty(&self) -> bool {
        self.phrases.is_empty()
    }

    /// The phrase `ws` (plural last word folded) as an object or a room.
    fn lookup(&self, ws: &[String]) -> (Option<(u8, String)>, bool) {
        let head = ws[..ws.len() - 1].join(" ");
        for last in singulars(&ws[ws.len() - 1]) {
            let p = if head.is_empty() {
                last
            } else {
                format!("{head} {last}")
            };
            // A room wins over a mapping row of the same words ("bathroom" is misc there).
            if self.rooms.contains(&p) {
                return match self.room_objects.get(&p) {
                    Some(&k) => (Some((k, p)), true),
                    None => (None, true),
                };
            }
            if ws.len() == 1 && self.not_objects.contains(&p) {
                continue;
            }
            if let Some(&k) = self.phrases.get(&p) {
                return (Some((k, p)), false);
            }
        }
        (None, false)
    }

    /// The longest object or room phrase starting at word `i`: its length in words and the
    /// object it names (`None` for a room without one); `None` when no phrase starts there.
    fn longest_phrase(&self, ws: &[String], i: usize) -> Option<(usize, Option<(u8, String)>)> {
        (1..=self.max_words.min(ws.len() - i)).rev().find_map(|n| {
            let (obj, room) = self.lookup(&ws[i..i + n]);
            (obj.is_some() || room).then_some((n, obj))
        })
    }

    fn scan(&self, ws: &[String], offset: usize, out: &mut Vec<ObjectToken>) {
        let mut i = 0;
        while i < ws.len() {
            match self.longest_phrase(ws, i) {
                Some((n, obj)) => {
                    if let Some((category, phrase)) = obj {
                        out.push(ObjectToken {
                            category,
                            phrase,
                            word: offset + i,
                        });
                    }
                    i += n;
                }
                None => i += 1,
            }
        }
    }

    /// The words of an instruction that no object or room phrase consumes, in order (the
    /// token-coverage diagnosis of issue 16: which nouns the parser misses).
    pub fn unmatched_words(&self, instruction: &str) -> Vec<String> {
        let ws = words(instruction);
        let mut out = Vec::new();
        let mut i = 0;
        while i < ws.len() {
            match self.longest_phrase(&ws, i) {
                Some((n, _)) => i += n,
                None => {
                    out.push(ws[i].clone());
                    i += 1;
                }
            }
        }
        out
    }

    /// The object tokens of an instruction; empty when it names no object (the navigation
    /// score of an empty token list is 0).
    pub fn object_tokens(&self, instruction: &str, order: TokenOrder) -> Vec<ObjectToken> {
        let mut out = Vec::new();
        match order {
            TokenOrder::Appearance => self.scan(&words(instruction), 0, &mut out),
            TokenOrder::ReversedSentences => {
                let mut offset = 0;
                let mut per: Vec<Vec<ObjectToken>> = Vec::new();
                for sentence in instruction.split(['.', '!', '?', ';']) {
                    let ws = words(sentence);
                    let mut toks = Vec::new();
                    self.scan(&ws, offset, &mut toks);
                    offset += ws.len();
                    per.push(toks);
                }
                out = per.into_iter().rev().flatten().collect();
            }
        }
        out
    }
}
