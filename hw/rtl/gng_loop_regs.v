// The GNG sample loop's register file (hw/gng_spec.toml, LOOP_REG_*) around gng_loop_core: the epoch's
// parameters, one host command (CMD, ARG0..3: the kernel's CLEAR, WRITE, READ of a node), CTRL (command
// start, clear edges, irq acknowledge and enable; status), CYCLES, INFO. Its port is a plain register-file
// port (one whole-word write a cycle, a combinational read of rd_addr), so each top puts its bus in front:
// gng_loop one gng_axil_regs, gng_soc one gng_axil_regs shared with its DMA registers.
// N_ACTIVE and MAX_NODES hold at most N_MAX; INV_DECAY (1 / decay, Q2.30) holds a value in [1, 2), which
// keeps the kernel's gain H in [1, 4). A command start or clear written while the loop is busy waits
// until it is idle (the stream stalls).
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_loop_regs #(
    parameter LANES = 16,           // distance lanes: a power of two, 1..64 (checked in gng_kernel)
    parameter N_MAX = `GNG_N_MAX,   // node slots: a power of two, max(4, LANES)..2**MARK_ENTRY_BITS (checked in gng_loop_core)
    parameter DEG = `GNG_DEG_MAX    // adjacency entries per row: 2..LIST_MAX - 1 (checked in gng_loop_seq)
) (
    input  wire        clk,
    input  wire        rst,
    input  wire        wr_en,            // the register file: a whole-word write of wr_data at wr_addr
    input  wire [7:0]  wr_addr,
    input  wire [31:0] wr_data,
    input  wire [7:0]  rd_addr,          // and the word at rd_addr, combinational
    output reg  [31:0] rd_data,
    input  wire [31:0] s_axis_tdata,
    input  wire        s_axis_tvalid,
    input  wire        s_axis_tlast,
    output wire        s_axis_tready,
    output wire [31:0] m_axis_tdata,
    output wire        m_axis_tvalid,
    output wire        m_axis_tlast,
    input  wire        m_axis_tready,
    output wire        irq,
    output wire        trace_valid,      // verification: a search result taken by the sequencer
    output wire [31:0] trace_result,
    output wire [31:0] trace_cycles      // the working cycles (CYCLES)
);
    reg [31:0] cmd, arg0, arg1, arg2, arg3;
    reg [`GNG_N_ACTIVE_BITS-1:0] n_active;
    reg [`GNG_RATE_BITS-1:0]     rate_win, rate_neigh;
    reg [`GNG_GAIN_BITS-1:0]     inv_decay;
    reg [`GNG_DIST2_BITS-1:0]    min_dist2;
    reg [`GNG_AGE_BITS-1:0]      max_age;
    reg [`GNG_N_ACTIVE_BITS-1:0] lam, max_nodes;
    reg [`GNG_RATE_BITS-1:0]     split;
    wire [`GNG_N_ACTIVE_BITS-1:0] n_nodes;
    /* verilator lint_off UNUSEDSIGNAL */  // the insertion trace is the core bench's
    wire                         trace_ins;
    wire [$clog2(N_MAX)-1:0]     trace_ins_slot;
    /* verilator lint_on UNUSEDSIGNAL */
    reg        start_req, clear_req, irq_ack, irq_en;
    localparam [31:0] INV_ONE = 32'd1 << `GNG_GAIN_FRAC_BITS;          // 1.0
    localparam [31:0] INV_MAX = (32'd2 << `GNG_GAIN_FRAC_BITS) - 32'd1; // the largest below 2.0
    wire       busy, pending;
    wire [31:0] cycles;

    gng_loop_core #(.LANES(LANES), .N_MAX(N_MAX), .DEG(DEG)) u_core (
        .clk(clk), .rst(rst), .n_active(n_active), .rate_win(rate_win), .rate_neigh(rate_neigh),
        .inv_decay(inv_decay), .min_dist2(min_dist2), .max_age(max_age), .lam(lam), .max_nodes(max_nodes),
        .split(split), .trace_ins(trace_ins), .trace_ins_slot(trace_ins_slot), .n_nodes(n_nodes),
        .host_start(start_req && !busy), .host_cmd(cmd), .host_arg0(arg0), .host_arg1(arg1),
        .host_arg2(arg2), .host_arg3(arg3), .host_clear_edges(clear_req && !busy && !start_req),
        .irq_ack(irq_ack), .busy(busy), .irq(pending), .cycles(cycles),
        .trace_valid(trace_valid), .trace_result(trace_result),
        .s_axis_tdata(s_axis_tdata), .s_axis_tvalid(s_axis_tvalid), .s_axis_tlast(s_axis_tlast),
        .s_axis_tready(s_axis_tready),
        .m_axis_tdata(m_axis_tdata), .m_axis_tvalid(m_axis_tvalid), .m_axis_tlast(m_axis_tlast),
        .m_axis_tready(m_axis_tready));

    assign irq = pending && irq_en;
    assign trace_cycles = cycles;

    always @(posedge clk) begin
        if (rst) begin
            cmd <= 32'd0;
            arg0 <= 32'd0;
            arg1 <= 32'd0;
            arg2 <= 32'd0;
            arg3 <= 32'd0;
            n_active <= 0;
            rate_win <= 0;
            rate_neigh <= 0;
            inv_decay <= INV_ONE;
            min_dist2 <= 0;
            max_age <= 0;
            lam <= 0;
            max_nodes <= 0;
            split <= 0;
            start_req <= 1'b0;
            clear_req <= 1'b0;
            irq_ack <= 1'b0;
            irq_en <= 1'b0;
        end else begin
            irq_ack <= 1'b0;
            if (start_req && !busy) start_req <= 1'b0;                     // the core takes it in this cycle
            else if (clear_req && !busy) clear_req <= 1'b0;
            if (wr_en) begin
                case (wr_addr)
                    `GNG_LOOP_REG_CTRL: begin
                        if (wr_data[`GNG_LOOP_CTRL_START_BIT]) start_req <= 1'b1;
                        if (wr_data[`GNG_LOOP_CTRL_CLEAR_EDGES_BIT]) clear_req <= 1'b1;
                        irq_ack <= wr_data[`GNG_LOOP_CTRL_IRQ_BIT];
                        irq_en <= wr_data[`GNG_LOOP_CTRL_IRQ_EN_BIT];
                    end
                    `GNG_LOOP_REG_CMD: cmd <= wr_data;
                    `GNG_LOOP_REG_ARG0: arg0 <= wr_data;
                    `GNG_LOOP_REG_ARG1: arg1 <= wr_data;
                    `GNG_LOOP_REG_ARG2: arg2 <= wr_data;
                    `GNG_LOOP_REG_ARG3: arg3 <= wr_data;
                    // at most N_MAX: a larger word holds N_MAX (the write-back's slots would wrap)
                    `GNG_LOOP_REG_N_ACTIVE: n_active <= (wr_data > N_MAX) ? N_MAX[`GNG_N_ACTIVE_BITS-1:0]
                                                                        : wr_data[`GNG_N_ACTIVE_BITS-1:0];
                    `GNG_LOOP_REG_RATE_WIN: rate_win <= wr_data[`GNG_RATE_BITS-1:0];
                    `GNG_LOOP_REG_RATE_NEIGH: rate_neigh <= wr_data[`GNG_RATE_BITS-1:0];
                    // in [1, 2): a word below 1.0 holds 1.0, one of 2.0 or more the largest below 2
                    `GNG_LOOP_REG_INV_DECAY: inv_decay <= (wr_data < INV_ONE) ? INV_ONE :
                                                          (wr_data > INV_MAX) ? INV_MAX : wr_data;
                    `GNG_LOOP_REG_MIN_DIST2_LO: min_dist2[31:0] <= wr_data;
                    `GNG_LOOP_REG_MIN_DIST2_HI: min_dist2[`GNG_DIST2_BITS-1:32] <= wr_data[`GNG_DIST2_BITS-33:0];
                    `GNG_LOOP_REG_MAX_AGE: max_age <= wr_data[`GNG_AGE_BITS-1:0];
                    `GNG_LOOP_REG_LAMBDA: lam <= wr_data[`GNG_N_ACTIVE_BITS-1:0];
                    // at most N_MAX: a larger word holds N_MAX (the cap then stops insertion before the
                    // slot index would wrap), and reads back as N_MAX
                    `GNG_LOOP_REG_MAX_NODES: max_nodes <= (wr_data > N_MAX) ? N_MAX[`GNG_N_ACTIVE_BITS-1:0]
                                                                          : wr_data[`GNG_N_ACTIVE_BITS-1:0];
                    `GNG_LOOP_REG_SPLIT: split <= wr_data[`GNG_RATE_BITS-1:0];
                    default: ;
                endcase
            end
        end
    end

    always @* begin
        case (rd_addr)
            `GNG_LOOP_REG_CTRL: rd_data = ({31'd0, pending} << `GNG_LOOP_CTRL_IRQ_BIT)
                                     | ({31'd0, irq_en} << `GNG_LOOP_CTRL_IRQ_EN_BIT)
                                     | ({31'd0, busy || start_req || clear_req} << `GNG_LOOP_CTRL_BUSY_BIT);
            `GNG_LOOP_REG_MAX_AGE: rd_data = {{(32 - `GNG_AGE_BITS){1'b0}}, max_age};
            `GNG_LOOP_REG_N_ACTIVE: rd_data = {{(32 - `GNG_N_ACTIVE_BITS){1'b0}}, n_active};
            `GNG_LOOP_REG_CYCLES: rd_data = cycles;
            `GNG_LOOP_REG_LAMBDA: rd_data = {{(32 - `GNG_N_ACTIVE_BITS){1'b0}}, lam};
            `GNG_LOOP_REG_MAX_NODES: rd_data = {{(32 - `GNG_N_ACTIVE_BITS){1'b0}}, max_nodes};
            `GNG_LOOP_REG_SPLIT: rd_data = {{(32 - `GNG_RATE_BITS){1'b0}}, split};
            `GNG_LOOP_REG_INV_DECAY: rd_data = inv_decay;
            `GNG_LOOP_REG_NODES: rd_data = {{(32 - `GNG_N_ACTIVE_BITS){1'b0}}, n_nodes};
            `GNG_LOOP_REG_INFO: rd_data = (N_MAX << `GNG_INFO_NMAX_LSB) | LANES;
            default: rd_data = 32'd0;
        endcase
    end
endmodule
