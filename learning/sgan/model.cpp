// Social-GAN's generator and discriminator (model.h).
#include "learning/sgan/model.h"

#include <cassert>
#include <cmath>

#include "learning/sgan/lstm_step.h"

namespace cg::sgan {

std::vector<std::pair<std::string, std::string>> SganDef::describe() const {
  auto s = [](int v) { return std::to_string(v); };
  return {{"obs_len", s(obs_len)},       {"pred_len", s(pred_len)},        {"embed", s(embed)},
          {"encoder_h", s(encoder_h)},   {"decoder_h", s(decoder_h)},      {"mlp", s(mlp)},
          {"noise", s(noise)},           {"pooling", s(pooling)},          {"pool_mlp", s(pool_mlp)},
          {"bottleneck", s(bottleneck)}, {"disc_h", s(disc_h)},            {"disc_global", s(disc_global)},
          {"disc_output_relu", s(disc_output_relu)}};
}

SganDef sgan_def(bool pooling) {
  SganDef d;
  d.pooling = pooling;
  d.disc_global = pooling;
  return d;
}

template <class S>
void init_linear(nn::Linear<S>& layer, nn::Rng& rng) {
  const double std_w = std::sqrt(2.0 / static_cast<double>(layer.in()));
  const double bound = 1.0 / std::sqrt(static_cast<double>(layer.in()));
  auto W = layer.W();
  for (Index j = 0; j < W.cols(); ++j)
    for (Index i = 0; i < W.rows(); ++i) W(i, j) = static_cast<S>(std_w * rng.normal());
  for (Index i = 0; i < layer.b().size(); ++i) layer.b()(i) = static_cast<S>(bound * (2 * rng.uniform() - 1));
}

template <class S>
void init_lstm(MatMap<S> W, nn::VecMap<S> b, nn::Rng& rng) {
  const double bound = 1.0 / std::sqrt(static_cast<double>(W.rows() / 4));
  auto u = [&] { return bound * (2 * rng.uniform() - 1); };
  for (Index j = 0; j < W.cols(); ++j)
    for (Index i = 0; i < W.rows(); ++i) W(i, j) = static_cast<S>(u());
  for (Index i = 0; i < b.size(); ++i) b(i) = static_cast<S>(u() + u());  // b_ih + b_hh
}

namespace {

template <class S>
void init_mlp(const nn::Mlp<S>& mlp, nn::Rng& rng) {
  for (const auto& l : mlp.layers()) {
    nn::Linear<S> view = l;  // shares the parameter pointers
    init_linear(view, rng);
  }
}

template <class S>
void init_pooling(SocialPooling<S>& pool, nn::Rng& rng) {
  init_linear(pool.embedding(), rng);
  init_linear(pool.layer1(), rng);
  init_linear(pool.layer2(), rng);
}

template <class S>
void init_encoder(DisplacementEncoder<S>& encoder, nn::Rng& rng) {
  init_linear(encoder.embedding(), rng);
  init_lstm(encoder.W(), encoder.b(), rng);
}

ParamLayout& unused_layout() {
  thread_local ParamLayout l;
  return l;
}

}  // namespace

// ---------------------------------------------------------------- Generator

template <class S>
Generator<S>::Generator(const SganDef& d, NoInit)
    : def_(d),
      encoder_(d.embed, d.encoder_h, layout_),
      pool_(d.embed, d.encoder_h, d.pool_mlp, d.bottleneck, d.pooling ? layout_ : unused_layout()),
      context_({d.encoder_h + (d.pooling ? d.bottleneck : 0), d.mlp, d.decoder_h - d.noise}, nn::Activation::ReLU,
               layout_),
      dec_embed_(2, d.embed, layout_),
      decoder_(d.embed, d.decoder_h, layout_),
      to_rel_(d.decoder_h, 2, layout_) {
  this->params_.setZero(layout_.size);
  this->grads_.setZero(layout_.size);
  bind();
}

template <class S>
Generator<S>::Generator(const SganDef& d, std::uint64_t seed) : Generator(d, NoInit{}) {
  nn::Rng rng(seed);
  init_encoder(encoder_, rng);
  if (def_.pooling) init_pooling(pool_, rng);
  init_mlp(context_, rng);
  init_linear(dec_embed_, rng);
  init_lstm(decoder_.W(), decoder_.b(), rng);
  init_linear(to_rel_, rng);
}

template <class S>
void Generator<S>::bind() {
  S* p = this->params_.data();
  S* g = this->grads_.data();
  encoder_.bind(p, g);
  if (def_.pooling) pool_.bind(p, g);
  context_.bind(p, g);
  dec_embed_.bind(p, g);
  decoder_.bind(p, g);
  to_rel_.bind(p, g);
}

template <class S>
const Mat<S>& Generator<S>::encode(const MatRef<S>& obs_rel, const MatRef<S>& last_pos, const SceneRanges& scenes) {
  const Index N = obs_rel.cols(), H = def_.encoder_h;
  assert(obs_rel.rows() == 2 * def_.obs_len);
  const Mat<S>& h = encoder_.forward(obs_rel);  // H x N
  if (def_.pooling) {
    ctx_in_.resize(H + def_.bottleneck, N);
    ctx_in_.topRows(H) = h;
    ctx_in_.bottomRows(def_.bottleneck) = pool_.forward(h, last_pos, scenes);
  } else {
    ctx_in_ = h;
  }
  ctx_ = context_.forward(ctx_in_).cwiseMax(S(0));  // make_mlp's ReLU after the last layer too
  return ctx_;
}

template <class S>
void Generator<S>::encode_backward(const MatRef<S>& dctx) {
  const Index H = def_.encoder_h;
  dpre_ = (ctx_.array() > S(0)).select(dctx.array(), S(0));
  context_.backward(dpre_, &dctx_in_);
  dh_ = dctx_in_.topRows(H);
  if (def_.pooling) pool_.backward(dctx_in_.bottomRows(def_.bottleneck), &dh_);
  encoder_.backward(dh_, nullptr);
}

template <class S>
const Mat<S>& Generator<S>::decode(const MatRef<S>& h0, const MatRef<S>& last_rel) {
  const Index B = h0.cols(), T = def_.pred_len;
  decoder_.start(h0, T);
  dec_in_.resize(2, T * B);
  rel_.resize(2, T * B);
  hs_.resize(def_.decoder_h, T * B);
  pred_.resize(2 * T, B);
  for (Index t = 0; t < T; ++t) {
    auto x = dec_in_.middleCols(t * B, B);
    if (t == 0) x = last_rel;
    else x = rel_.middleCols((t - 1) * B, B);
    dec_embed_.forward(x, xe_);
    hs_.middleCols(t * B, B) = decoder_.step(xe_);
    to_rel_.forward(hs_.middleCols(t * B, B), drel_t_);
    rel_.middleCols(t * B, B) = drel_t_;
    pred_.middleRows(2 * t, 2) = drel_t_;
  }
  return pred_;
}

template <class S>
void Generator<S>::decode_backward(const MatRef<S>& dpred, Mat<S>& dh0) {
  const Index B = pred_.cols(), T = def_.pred_len;
  drel_.resize(2, T * B);
  dxe_.resize(def_.embed, T * B);
  for (Index t = T; t-- > 0;) {
    // rel_t feeds the output and, through the embedding, step t+1's input.
    drel_t_ = dpred.middleRows(2 * t, 2);
    if (t + 1 < T) drel_t_.noalias() += dec_embed_.W().transpose() * dxe_.middleCols((t + 1) * B, B);
    drel_.middleCols(t * B, B) = drel_t_;
    dh_t_.noalias() = to_rel_.W().transpose() * drel_t_;
    decoder_.backward_step(dh_t_, dx_);
    dxe_.middleCols(t * B, B) = dx_;
  }
  decoder_.finish_backward(dh0);
  to_rel_.backward(hs_, drel_, nullptr);
  dec_embed_.backward(dec_in_, dxe_, nullptr);
}

template <class S>
void Generator<S>::sample(const MatRef<S>& h0, const MatRef<S>& last_rel, Index steps, Mat<S>& pred) const {
  const Index B = h0.cols(), H = def_.decoder_h, E = def_.embed;
  assert(steps >= 1 && steps <= def_.pred_len && h0.rows() == H && last_rel.cols() == B);
  const auto W = decoder_.W();                             // 4H x (E + H) = [W_x | W_h]
  const Mat<S> WxE = W.leftCols(E) * dec_embed_.W();       // 4H x 2: W_x W_de
  const Mat<S> A = W.rightCols(H) + WxE * to_rel_.W();     // 4H x H: W_h + W_x W_de W_r
  const Vec<S> b0 = decoder_.b() + W.leftCols(E) * dec_embed_.b();  // step 0: input W_de last_rel + b_de
  const Vec<S> b1 = b0 + WxE * to_rel_.b();                         // later: input from h_{t-1}
  Mat<S> G(4 * H, B), c(H, B), h = h0;
  pred.resize(2 * steps, B);
  for (Index t = 0; t < steps; ++t) {
    // h and c are overwritten in place (a column's h_{t-1} is read before its h_t is written).
    if (t == 0) {
      G.noalias() = WxE * last_rel;
      lstm_step<S>(H, B, W.rightCols(H).data(), H, h.data(), H, G.data(), b0.data(), G.data(), nullptr, c.data(),
                   nullptr, h.data(), H);
    } else {
      lstm_step<S>(H, B, A.data(), H, h.data(), H, nullptr, b1.data(), G.data(), c.data(), c.data(), nullptr,
                   h.data(), H);
    }
    auto rel = pred.middleRows(2 * t, 2);
    rel.noalias() = to_rel_.W() * h;
    rel.colwise() += to_rel_.b();
  }
}

template <class S>
void initial_state(const MatRef<S>& ctx, const MatRef<S>& z, const SceneRanges& scenes, Mat<S>& h0) {
  const Index C = ctx.rows();
  h0.resize(C + z.rows(), ctx.cols());
  h0.topRows(C) = ctx;
  for (size_t s = 0; s < scenes.size(); ++s)
    for (Index i = scenes[s].first; i < scenes[s].second; ++i)
      h0.col(i).tail(z.rows()) = z.col(static_cast<Index>(s));
}

// ---------------------------------------------------------------- TrajectoryDiscriminator

template <class S>
TrajectoryDiscriminator<S>::TrajectoryDiscriminator(const SganDef& d, NoInit)
    : def_(d),
      encoder_(d.embed, d.disc_h, layout_),
      pool_(d.embed, d.disc_h, d.pool_mlp, d.disc_h, d.disc_global ? layout_ : unused_layout()),
      classifier_({d.disc_h, d.mlp, 1}, nn::Activation::ReLU, layout_) {
  this->params_.setZero(layout_.size);
  this->grads_.setZero(layout_.size);
  bind();
}

template <class S>
TrajectoryDiscriminator<S>::TrajectoryDiscriminator(const SganDef& d, std::uint64_t seed)
    : TrajectoryDiscriminator(d, NoInit{}) {
  nn::Rng rng(seed);
  init_encoder(encoder_, rng);
  if (def_.disc_global) init_pooling(pool_, rng);
  init_mlp(classifier_, rng);
}

template <class S>
void TrajectoryDiscriminator<S>::bind() {
  S* p = this->params_.data();
  S* g = this->grads_.data();
  encoder_.bind(p, g);
  if (def_.disc_global) pool_.bind(p, g);
  classifier_.bind(p, g);
}

template <class S>
const Mat<S>& TrajectoryDiscriminator<S>::forward(const MatRef<S>& traj_rel, const MatRef<S>& first_pos,
                                                  const SceneRanges& scenes) {
  assert(traj_rel.rows() == 2 * (def_.obs_len + def_.pred_len));
  rows_ = traj_rel.rows();
  const Mat<S>& h = encoder_.forward(traj_rel);
  scores_ = def_.disc_global ? classifier_.forward(pool_.forward(h, first_pos, scenes)) : classifier_.forward(h);
  if (def_.disc_output_relu) scores_ = scores_.cwiseMax(S(0));
  return scores_;
}

template <class S>
bool TrajectoryDiscriminator<S>::feature_backward(const MatRef<S>& dscores) {
  if (def_.disc_output_relu) {
    dlogit_ = (scores_.array() > S(0)).select(dscores.array(), S(0));
  } else {
    dlogit_ = dscores;
  }
  // A ReLU'd score of 0 passes no gradient; when no score does (the usual case for generated
  // trajectories once D rejects them), nothing below the classifier receives any.
  if (dlogit_.isZero(0)) return false;
  classifier_.backward(dlogit_, &dfeat_);
  if (def_.disc_global) {
    dh_.setZero(def_.disc_h, dfeat_.cols());
    pool_.backward(dfeat_, &dh_);
  } else {
    dh_ = dfeat_;
  }
  return true;
}

template <class S>
void TrajectoryDiscriminator<S>::backward(const MatRef<S>& dscores, Mat<S>* dtraj_rel) {
  if (feature_backward(dscores)) {
    encoder_.backward(dh_, dtraj_rel);
  } else if (dtraj_rel) {
    dtraj_rel->setZero(rows_, scores_.cols());
  }
}

template <class S>
bool TrajectoryDiscriminator<S>::predicted_backward(const MatRef<S>& dscores, Mat<S>& dtraj_rel) {
  if (feature_backward(dscores)) {
    encoder_.input_backward(dh_, def_.obs_len, dtraj_rel);
    return true;
  }
  dtraj_rel.setZero(rows_, scores_.cols());
  return false;
}

template void init_linear<float>(nn::Linear<float>&, nn::Rng&);
template void init_linear<double>(nn::Linear<double>&, nn::Rng&);
template void init_lstm<float>(MatMap<float>, nn::VecMap<float>, nn::Rng&);
template void init_lstm<double>(MatMap<double>, nn::VecMap<double>, nn::Rng&);
template class Generator<float>;
template class Generator<double>;
template class TrajectoryDiscriminator<float>;
template class TrajectoryDiscriminator<double>;
template void initial_state<float>(const MatRef<float>&, const MatRef<float>&, const SceneRanges&, Mat<float>&);
template void initial_state<double>(const MatRef<double>&, const MatRef<double>&, const SceneRanges&, Mat<double>&);

}  // namespace cg::sgan
