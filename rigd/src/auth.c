/* Nonces and HMAC-SHA256 proofs of the handshake (docs/rig-protocol.md), with OpenSSL. */
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <openssl/rand.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

static void hex(const unsigned char *b, size_t n, char *out) {
    static const char digits[] = "0123456789abcdef";
    for (size_t i = 0; i < n; i++) {
        out[2 * i] = digits[b[i] >> 4];
        out[2 * i + 1] = digits[b[i] & 15];
    }
    out[2 * n] = '\0';
}

int vsrig_nonce(char out[33]) {
    unsigned char b[16];
    if (RAND_bytes(b, sizeof b) != 1) return -1;
    hex(b, sizeof b, out);
    return 0;
}

void vsrig_proof(const unsigned char *token, size_t token_len, const char *server_nonce,
                 const char *client_nonce, const char *role, char out[65]) {
    char msg[512];
    int n = snprintf(msg, sizeof msg, "%s/%d|%s|%s|%s", VSRIG_PROTOCOL, VSRIG_VERSION, role,
                     server_nonce, client_nonce);
    if (n < 0 || (size_t)n >= sizeof msg) n = (int)sizeof msg - 1;
    unsigned char mac[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    HMAC(EVP_sha256(), token, (int)token_len, (const unsigned char *)msg, (size_t)n, mac, &len);
    hex(mac, len, out);
}

int vsrig_proofs_match(const char *a, const char *b) {
    size_t na = strlen(a), nb = strlen(b);
    if (na != nb) return 0;
    return CRYPTO_memcmp(a, b, na) == 0;
}
