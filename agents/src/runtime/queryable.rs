//! Queryables: an agent answers `get`s for its status and for the latest messages it holds,
//! so that a client that (re)starts can ask instead of waiting for the next publication.

use std::collections::{BTreeMap, VecDeque};
use std::sync::{Arc, Mutex};

use same_schemas::{Message, MessageKey, codec};
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::query::Query;

/// A background queryable; it is undeclared when this handle is dropped.
#[derive(Debug)]
pub struct Served {
    task: tokio::task::JoinHandle<()>,
}

impl Drop for Served {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// Declares a queryable on `keyexpr` that answers each query with the `(key, JSON)` pairs that
/// `answer` gives for the query's key expression.
pub async fn serve<F>(session: &Session, keyexpr: &str, answer: F) -> anyhow::Result<Served>
where
    F: Fn(&KeyExpr<'_>) -> Vec<(String, Vec<u8>)> + Send + Sync + 'static,
{
    let queryable = session
        .declare_queryable(keyexpr.to_owned())
        .await
        .map_err(|e| anyhow::anyhow!("declaring queryable {keyexpr}: {e}"))?;
    let task = tokio::spawn(async move {
        while let Ok(query) = queryable.recv_async().await {
            reply_all(&query, answer(query.key_expr())).await;
        }
    });
    Ok(Served { task })
}

async fn reply_all(query: &Query, replies: Vec<(String, Vec<u8>)>) {
    for (key, bytes) in replies {
        if let Err(e) = query
            .reply(key.clone(), bytes)
            .encoding(Encoding::APPLICATION_JSON)
            .await
        {
            tracing::warn!(key, "could not reply to a query: {e}");
        }
    }
}

/// The latest message of each key an agent published, for at most `capacity` keys (the
/// oldest key is forgotten first). Cheap to clone; clones share the store.
#[derive(Debug, Clone)]
pub struct LatestStore {
    inner: Arc<Mutex<Latest>>,
}

#[derive(Debug)]
struct Latest {
    capacity: usize,
    by_key: BTreeMap<String, Vec<u8>>,
    order: VecDeque<String>,
}

impl LatestStore {
    /// A store of at most `capacity` (at least 1) keys.
    pub fn new(capacity: usize) -> Self {
        Self {
            inner: Arc::new(Mutex::new(Latest {
                capacity: capacity.max(1),
                by_key: BTreeMap::new(),
                order: VecDeque::new(),
            })),
        }
    }

    /// Keeps `message` as the latest on `key`. A message that does not encode is not kept.
    pub fn insert<M: Message>(&self, key: &MessageKey, message: &M) {
        let Ok(bytes) = codec::encode(message) else {
            return;
        };
        let key = key.to_string();
        let Ok(mut latest) = self.inner.lock() else {
            return;
        };
        if latest.by_key.insert(key.clone(), bytes).is_some() {
            latest.order.retain(|k| *k != key);
        }
        latest.order.push_back(key);
        while latest.order.len() > latest.capacity {
            if let Some(old) = latest.order.pop_front() {
                latest.by_key.remove(&old);
            }
        }
    }

    /// The stored `(key, JSON)` pairs whose key intersects `keyexpr`, in key order.
    pub fn matching(&self, keyexpr: &KeyExpr<'_>) -> Vec<(String, Vec<u8>)> {
        let Ok(latest) = self.inner.lock() else {
            return Vec::new();
        };
        latest
            .by_key
            .iter()
            .filter(|(k, _)| KeyExpr::try_from(k.as_str()).is_ok_and(|k| k.intersects(keyexpr)))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }
}
