// GNG sample loop in fabric, fixed node count (a step of issue 10; no insertion, no AXI4-Lite yet):
// samples arrive on an AXI4-Stream and each runs, with no host access in between:
//   1. gng_kernel's fused sweep with search (the marks of the previous sample applied first, the errors
//      decayed if the previous sample was an update);
//   2. gng_loop_seq on the search result: the adjacency's UPDATE(winner, second) and the marks of the
//      next sweep (the winner's surviving neighbours move, the nodes left without edges are killed).
// After the epoch's last sample (TLAST) a flush sweep (no search) applies the last marks and decay, then
// the node and edge tables go out on the output stream, TLAST on the last word, and irq rises (until
// irq_ack). The node count stays fixed: no insertion (lambda) in this version.
// Sample word (hw/gng_spec.toml [fields], LOOP_*): x [11:0], y [23:12] (integer pixels).
// Output frame: per slot < n_active three words: {valid [31], x [19:0]}, y [19:0], error [31:0]; then one
// EDGE word per edge (gng_update's format: tag 2 [31:30], b [9:0], a [19:10], age [27:20], a < b, rows in
// slot order); then END (tag 3, edge count [15:0], TLAST).
// Host port (while idle, the stream waits): host_start runs one kernel command (host_cmd, host_arg*:
// CLEAR, WRITE of a node, ...), host_clear_edges empties the adjacency.
// `cycles` counts the working cycles (not those waiting for a sample, not those with an output word held
// by TREADY low): a sample costs the kernel's sweep + the sequencer's command + LOOP_SAMPLE_OVERHEAD.
// Reset clears the registers, not the node and edge memories (block RAM): clear both first.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_loop_core #(
    parameter LANES = 16,           // distance lanes: a power of two, 1..64 (checked by gng_kernel)
    parameter N_MAX = `GNG_N_MAX,   // node slots: a power of two, max(4, LANES)..2**MARK_ENTRY_BITS
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..LIST_MAX - 1 (checked by gng_loop_seq)
) (
    input  wire                          clk,
    input  wire                          rst,
    // parameters, held for the epoch
    input  wire [`GNG_N_ACTIVE_BITS-1:0] n_active,   // slots swept and written back: 2..N_MAX
    input  wire [`GNG_RATE_BITS-1:0]     rate_win,
    input  wire [`GNG_RATE_BITS-1:0]     rate_neigh,
    input  wire [`GNG_RATE_BITS-1:0]     decay,
    input  wire [`GNG_DIST2_BITS-1:0]    min_dist2,
    input  wire [`GNG_AGE_BITS-1:0]      max_age,
    // host commands while idle
    input  wire                          host_start,
    input  wire [31:0]                   host_cmd,
    input  wire [31:0]                   host_arg0,
    input  wire [31:0]                   host_arg1,
    input  wire [31:0]                   host_arg2,
    input  wire [31:0]                   host_arg3,
    input  wire                          host_clear_edges,
    input  wire                          irq_ack,
    output wire                          busy,
    output reg                           irq,
    output reg  [31:0]                   cycles,
    output wire                          trace_valid,  // a search result taken by the sequencer
    output wire [31:0]                   trace_result, //   (the kernel's RES_WIN word)
    // AXI4-Stream in: samples, TLAST on the epoch's last
    /* verilator lint_off UNUSEDSIGNAL */  // bits [31:24] of a sample word are zero
    input  wire [31:0]                   s_axis_tdata,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire                          s_axis_tvalid,
    input  wire                          s_axis_tlast,
    output wire                          s_axis_tready,
    // AXI4-Stream out: the node and edge tables, END with TLAST
    output reg  [31:0]                   m_axis_tdata,
    output reg                           m_axis_tvalid,
    output reg                           m_axis_tlast,
    input  wire                          m_axis_tready
);
    localparam IW = $clog2(N_MAX);
    localparam AW = `GNG_AGE_BITS;
    localparam CB = `GNG_COORD_INT_BITS + `GNG_COORD_FRAC_BITS;
    localparam SB = `GNG_SAMPLE_BITS;

    generate
        if (N_MAX < 4 || N_MAX < LANES || N_MAX > (1 << `GNG_MARK_ENTRY_BITS) || (N_MAX & (N_MAX - 1)) != 0) begin : g_bad_n_max
            GNG_LOOP_N_MAX_must_be_a_power_of_two_from_max_4_LANES_to_2_pow_MARK_ENTRY_BITS bad_parameter();
        end
    endgenerate

    localparam [3:0] S_IDLE = 4'd0, S_KSTART = 4'd1, S_KWAIT = 4'd2, S_SSTART = 4'd3, S_SWAIT = 4'd4,
                     S_NOUT = 4'd5, S_EDGES = 4'd6, S_EOUT = 4'd7, S_END = 4'd8, S_ENDOUT = 4'd9;
    localparam [2:0] P_SAMPLE = 3'd0, P_FLUSH = 3'd1, P_HOST = 3'd2, P_NODE = 3'd3, P_ROW = 3'd4,
                     P_CLEAR = 3'd5;

    reg [3:0]    state;
    reg [2:0]    phase;
    reg [31:0]   cmd_r, arg0_r, arg1_r, arg2_r, arg3_r;
    reg          last_r, pend;
    reg [IW-1:0] slot;
    reg [1:0]    wsel;
    reg [15:0]   edges;
    reg [DEG-1:0] emask;

    wire [15:0] n_last = n_active - 16'd1;
    assign s_axis_tready = (state == S_IDLE) && !host_start && !host_clear_edges;
    assign busy = (state != S_IDLE);
    wire take = s_axis_tvalid && s_axis_tready;
    wire held = m_axis_tvalid && !m_axis_tready;
    wire wait_in = (state == S_IDLE) && !take && !host_start && !host_clear_edges;

    // ---------------------------------------------------------------- the kernel and the sequencer
    wire        kdone, sdone, s_updated, mark_push, mark_kill;
    wire [31:0] mark_word, res_win;
    wire [CB-1:0] res_x, res_y;
    wire [`GNG_ERR_BITS-1:0] res_err;
    wire        res_valid;
    /* verilator lint_off UNUSEDSIGNAL */  // the loop sequences on done; the other results are the host's later
    wire        kbusy, sbusy;
    wire [4:0]  list_count;
    wire [31:0] kcycles, res_max;
    wire [`GNG_ERR_BITS-1:0] res_maxerr;
    wire [`GNG_DSUM_BITS-1:0] dsum;
    wire [15:0] scycles;
    wire [DEG*AW-1:0] s_age;
    /* verilator lint_on UNUSEDSIGNAL */
    wire [DEG-1:0]    s_valid;
    wire [DEG*IW-1:0] s_nb;
    gng_kernel #(.LANES(LANES), .N_MAX(N_MAX)) u_kernel (
        .clk(clk), .rst(rst), .start(state == S_KSTART), .cmd(cmd_r),
        .arg0(arg0_r), .arg1(arg1_r), .arg2(arg2_r), .arg3(arg3_r),
        .n_active(n_active), .rate_win(rate_win), .rate_neigh(rate_neigh), .decay(decay),
        .min_dist2(min_dist2), .mark_push(mark_push), .mark_kill(mark_kill), .mark_word(mark_word),
        .busy(kbusy), .done(kdone), .list_count(list_count), .cycles(kcycles),
        .res_win(res_win), .res_max(res_max), .res_maxerr(res_maxerr), .dsum(dsum),
        .res_x(res_x), .res_y(res_y), .res_err(res_err), .res_valid(res_valid));
    wire [1:0] sop = (phase == P_SAMPLE) ? `GNG_ADJ_OP_UPDATE : (phase == P_ROW) ? `GNG_ADJ_OP_READ : `GNG_ADJ_OP_CLEAR;
    gng_loop_seq #(.N_MAX(N_MAX), .DEG(DEG)) u_seq (
        .clk(clk), .rst(rst), .start(state == S_SSTART), .op(sop), .result(res_win), .node_a(slot),
        .max_age(max_age), .busy(sbusy), .done(sdone), .cycles(scycles), .updated(s_updated),
        .mark_push(mark_push), .mark_kill(mark_kill), .mark_word(mark_word),
        .res_valid(s_valid), .res_nb(s_nb), .res_age(s_age));
    assign trace_valid = (state == S_SSTART) && (phase == P_SAMPLE);
    assign trace_result = res_win;

    // the lowest pending edge entry of the row read, one-hot, and its word (AND-OR)
    reg [DEG-1:0] edge_oh;
    reg [IW-1:0]  nb_pick;
    reg [AW-1:0]  age_pick;
    integer j, k;
    always @* begin
        nb_pick = {IW{1'b0}};
        age_pick = {AW{1'b0}};
        for (j = 0; j < DEG; j = j + 1) begin
            edge_oh[j] = emask[j];
            for (k = 0; k < j; k = k + 1) edge_oh[j] = edge_oh[j] & !emask[k];
            if (edge_oh[j]) begin
                nb_pick = nb_pick | s_nb[j*IW +: IW];
                age_pick = age_pick | s_age[j*AW +: AW];
            end
        end
    end

    localparam [31:0] OP_SWEEP = `GNG_OP_SWEEP, OP_READ = `GNG_OP_READ;
    localparam [1:0] TAG_EDGE = `GNG_UPD_TAG_EDGE, TAG_END = `GNG_UPD_TAG_END;
    always @(posedge clk) begin
        if (rst) begin
            state <= S_IDLE;
            phase <= P_SAMPLE;
            irq <= 1'b0;
            cycles <= 32'd0;
            cmd_r <= 32'd0;
            arg0_r <= 32'd0;
            arg1_r <= 32'd0;
            arg2_r <= 32'd0;
            arg3_r <= 32'd0;
            last_r <= 1'b0;
            pend <= 1'b0;
            slot <= 0;
            wsel <= 2'd0;
            edges <= 16'd0;
            emask <= 0;
            m_axis_tdata <= 32'd0;
            m_axis_tvalid <= 1'b0;
            m_axis_tlast <= 1'b0;
        end else begin
            if (irq_ack) irq <= 1'b0;
            if (!wait_in && !held) cycles <= cycles + 32'd1;
            case (state)
                S_IDLE: if (host_start) begin
                    cmd_r <= host_cmd;
                    arg0_r <= host_arg0;
                    arg1_r <= host_arg1;
                    arg2_r <= host_arg2;
                    arg3_r <= host_arg3;
                    phase <= P_HOST;
                    state <= S_KSTART;
                end else if (host_clear_edges) begin
                    phase <= P_CLEAR;
                    state <= S_SSTART;
                end else if (take) begin
                    cmd_r <= (OP_SWEEP << `GNG_CMD_OP_LSB) | (32'd1 << `GNG_CMD_SEARCH_BIT)
                             | ({31'd0, pend} << `GNG_CMD_DECAY_BIT)
                             | ({{(32 - SB){1'b0}}, s_axis_tdata[`GNG_LOOP_X_LSB +: SB]} << `GNG_CMD_X_LSB)
                             | ({{(32 - SB){1'b0}}, s_axis_tdata[`GNG_LOOP_Y_LSB +: SB]} << `GNG_CMD_Y_LSB);
                    last_r <= s_axis_tlast;
                    phase <= P_SAMPLE;
                    state <= S_KSTART;
                end
                S_KSTART: state <= S_KWAIT;  // the kernel takes the command
                S_KWAIT: if (kdone) begin
                    case (phase)
                        P_SAMPLE: state <= S_SSTART;
                        P_FLUSH: begin  // the write-back: READ slot 0
                            pend <= 1'b0;
                            slot <= 0;
                            cmd_r <= OP_READ << `GNG_CMD_OP_LSB;
                            arg0_r <= 32'd0;
                            phase <= P_NODE;
                            state <= S_KSTART;
                        end
                        P_NODE: begin
                            m_axis_tdata <= {res_valid, {(31 - CB){1'b0}}, res_x};
                            m_axis_tvalid <= 1'b1;
                            m_axis_tlast <= 1'b0;
                            wsel <= 2'd0;
                            state <= S_NOUT;
                        end
                        default: state <= S_IDLE;  // P_HOST
                    endcase
                end
                S_SSTART: state <= S_SWAIT;  // the sequencer takes the command
                S_SWAIT: if (sdone) begin
                    case (phase)
                        P_SAMPLE: begin
                            pend <= s_updated;
                            if (last_r) begin  // the flush sweep: the last marks and decay, no search
                                cmd_r <= (OP_SWEEP << `GNG_CMD_OP_LSB) | ({31'd0, s_updated} << `GNG_CMD_DECAY_BIT);
                                phase <= P_FLUSH;
                                state <= S_KSTART;
                            end else begin
                                state <= S_IDLE;
                            end
                        end
                        P_ROW: begin
                            for (j = 0; j < DEG; j = j + 1)
                                emask[j] <= s_valid[j] && s_nb[j*IW +: IW] > slot;
                            state <= S_EDGES;
                        end
                        default: state <= S_IDLE;  // P_CLEAR
                    endcase
                end
                S_NOUT: if (m_axis_tready) begin
                    case (wsel)
                        2'd0: m_axis_tdata <= {{(32 - CB){1'b0}}, res_y};
                        2'd1: m_axis_tdata <= res_err;
                        default: m_axis_tvalid <= 1'b0;
                    endcase
                    wsel <= wsel + 2'd1;
                    if (wsel == 2'd2) begin
                        if ({{(16 - IW){1'b0}}, slot} == n_last) begin  // the edges: READ row 0
                            slot <= 0;
                            phase <= P_ROW;
                            state <= S_SSTART;
                        end else begin
                            slot <= slot + 1'b1;
                            arg0_r <= {{(32 - IW){1'b0}}, slot + 1'b1};
                            state <= S_KSTART;
                        end
                    end
                end
                S_EDGES: if (emask == 0) begin
                    if ({{(16 - IW){1'b0}}, slot} == n_last) begin
                        state <= S_END;
                    end else begin
                        slot <= slot + 1'b1;
                        state <= S_SSTART;
                    end
                end else begin
                    m_axis_tdata <= ({30'd0, TAG_EDGE} << `GNG_UPD_TAG_LSB)
                                    | ({{(32 - AW){1'b0}}, age_pick} << `GNG_UPD_EDGE_AGE_LSB)
                                    | ({{(32 - IW){1'b0}}, slot} << `GNG_UPD_EDGE_A_LSB) | {{(32 - IW){1'b0}}, nb_pick};
                    m_axis_tvalid <= 1'b1;
                    m_axis_tlast <= 1'b0;
                    emask <= emask & ~edge_oh;
                    edges <= edges + 16'd1;
                    state <= S_EOUT;
                end
                S_EOUT: if (m_axis_tready) begin
                    m_axis_tvalid <= 1'b0;
                    state <= S_EDGES;
                end
                S_END: begin
                    m_axis_tdata <= ({30'd0, TAG_END} << `GNG_UPD_TAG_LSB) | {16'd0, edges};
                    m_axis_tvalid <= 1'b1;
                    m_axis_tlast <= 1'b1;
                    state <= S_ENDOUT;
                end
                S_ENDOUT: if (m_axis_tready) begin
                    m_axis_tvalid <= 1'b0;
                    m_axis_tlast <= 1'b0;
                    edges <= 16'd0;
                    irq <= 1'b1;
                    phase <= P_SAMPLE;
                    state <= S_IDLE;
                end
                default: state <= S_IDLE;
            endcase
        end
    end
endmodule
