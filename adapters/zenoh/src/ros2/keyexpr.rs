//! rmw_zenoh's naming: the key expression a topic's samples go to, the
//! liveliness tokens that put a node and its publishers in the ROS graph
//! (`ros2 node list`, `ros2 topic list`), the attachment every sample
//! carries, and the QoS text of a token.

use sha2::{Digest, Sha256};

/// The node's name (its namespace is the spec's).
pub const NODE_NAME: &str = "omnisurf";

/// The QoS of every publisher, as rmw_zenoh writes it in a token
/// (`reliability:durability:history,depth:deadline:lifespan:liveliness`,
/// rmw enum values): reliable (1), volatile (2), keep last (1) 10. Written
/// out in full, so it means the same whatever a reader's defaults are.
pub const QOS: &str = "1:2:1,10:,:,:,,";

/// `pkg/msg/Name` as rmw_zenoh names it in keys: `pkg::msg::dds_::Name_`.
pub fn dds_type_name(ros_type: &str) -> String {
    match ros_type.rsplit_once('/') {
        Some((path, name)) => format!("{}::dds_::{name}_", path.replace('/', "::")),
        None => ros_type.to_owned(),
    }
}

/// A ROS name in one key chunk: every `/` becomes `%` (the root `/` is `%`).
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The samples of topic `fq_topic` (`/ns/leaf`):
/// `<domain>/<topic without the leading slash>/<dds type>/<type hash>`.
pub fn topic_key(domain: u32, fq_topic: &str, ros_type: &str, hash: &str) -> String {
    let topic = fq_topic.trim_matches('/');
    format!("{domain}/{topic}/{}/{hash}", dds_type_name(ros_type))
}

/// Who the tokens are about: a session and the one node in it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// The ROS domain id.
    pub domain: u32,
    /// The Zenoh session's id, as Zenoh prints it.
    pub zid: String,
    /// The node's namespace (`/` or `/a/b`).
    pub namespace: String,
}

impl Node {
    /// The node's id in its session (its first and only node).
    pub const ID: u32 = 0;

    /// `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<name>`;
    /// the enclave is the default one, `/`.
    pub fn token(&self) -> String {
        format!(
            "@ros2_lv/{}/{}/{id}/{id}/NN/%/{}/{NODE_NAME}",
            self.domain,
            self.zid,
            mangle(&self.namespace),
            id = Self::ID,
        )
    }

    /// The token of publisher `entity` (1, 2...) of `fq_topic`:
    /// the node's token's fields, then `<topic>/<dds type>/<hash>/<qos>`.
    pub fn publisher_token(
        &self,
        entity: u32,
        fq_topic: &str,
        ros_type: &str,
        hash: &str,
    ) -> String {
        format!(
            "@ros2_lv/{}/{}/{}/{entity}/MP/%/{}/{NODE_NAME}/{}/{}/{hash}/{QOS}",
            self.domain,
            self.zid,
            Self::ID,
            mangle(&self.namespace),
            mangle(fq_topic),
            dds_type_name(ros_type),
        )
    }
}

/// A publisher's GID: rmw_zenoh hashes the publisher's token into 16 bytes
/// (with XXH3); here the first 16 bytes of its SHA-256, as unique.
pub fn gid(token: &str) -> [u8; 16] {
    let d = Sha256::digest(token.as_bytes());
    let mut g = [0u8; 16];
    g.copy_from_slice(&d[..16]);
    g
}

/// The attachment rmw_zenoh expects on every sample (Jazzy since 0.2.4):
/// Zenoh's serialization of `(i64 sequence number, i64 source time in ns
/// since the Unix epoch, [u8; 16] source gid)`: two little-endian `i64`s,
/// the gid's length as a LEB128 varint (one byte, 16), the gid.
pub fn attachment(seq: i64, source_ns: i64, gid: &[u8; 16]) -> [u8; 33] {
    let mut a = [0u8; 33];
    a[..8].copy_from_slice(&seq.to_le_bytes());
    a[8..16].copy_from_slice(&source_ns.to_le_bytes());
    a[16] = 16;
    a[17..].copy_from_slice(gid);
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_tokens_follow_rmw_zenoh() {
        assert_eq!(
            dds_type_name("std_msgs/msg/String"),
            "std_msgs::msg::dds_::String_"
        );
        assert_eq!(
            topic_key(0, "/chatter", "std_msgs/msg/String", "RIHS01_ab"),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_ab"
        );
        assert_eq!(
            topic_key(
                7,
                "/lab/wall/touches",
                "omnisurf_msgs/msg/TouchArray",
                "RIHS01_cd"
            ),
            "7/lab/wall/touches/omnisurf_msgs::msg::dds_::TouchArray_/RIHS01_cd"
        );
        let node = Node {
            domain: 7,
            zid: "1f2e".into(),
            namespace: "/lab/wall".into(),
        };
        assert_eq!(node.token(), "@ros2_lv/7/1f2e/0/0/NN/%/%lab%wall/omnisurf");
        assert_eq!(
            node.publisher_token(2, "/lab/wall/touches", "omnisurf_msgs/msg/TouchArray", "RIHS01_cd"),
            "@ros2_lv/7/1f2e/0/2/MP/%/%lab%wall/omnisurf/%lab%wall%touches/omnisurf_msgs::msg::dds_::TouchArray_/RIHS01_cd/1:2:1,10:,:,:,,"
        );
        let root = Node {
            namespace: "/".into(),
            ..node
        };
        assert_eq!(root.token(), "@ros2_lv/7/1f2e/0/0/NN/%/%/omnisurf");
        // Six QoS fields, as rmw_zenoh's parser wants.
        assert_eq!(QOS.split(':').count(), 6);
    }

    #[test]
    fn the_attachment_is_zenoh_serialized() {
        let g = gid("x");
        let a = attachment(3, -2, &g);
        assert_eq!(a[..8], [3, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(a[8..16], [0xFE, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]);
        assert_eq!(a[16], 16);
        assert_eq!(a[17..], g);
        assert_ne!(gid("x"), gid("y"));
    }
}
